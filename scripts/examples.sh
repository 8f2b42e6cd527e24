#!/usr/bin/env bash
# The two example tasks beyond the line formations (docs/results.md, Example tasks): each
# spec validated, trained from its shipped demonstrations, and evaluated through its scenario
# on evaluation seeds 7000-7019 (the demonstrations came from seeds 100-308).
set -euo pipefail
BIN=${1:-.venv/bin}
OUT=${2:-out}
SEEDS=${SEEDS:-20}
mkdir -p "$OUT"
set -x
"$BIN/hitabc" validate specs/forage/forage.hitab specs/guard/guard.hitab
"$BIN/hitabc" train specs/forage/forage.hitab --demos specs/forage/demos -o "$OUT/forage.json"
"$BIN/hitabc" train specs/guard/guard.hitab --demos specs/guard/demos --demos specs/forage/demos \
    -o "$OUT/guard.json"
"$BIN/hitabc" eval "$OUT/forage.json" --scenario Forage --seeds "$SEEDS" --first-seed 7000 -q \
    -o "$OUT/eval-forage"
"$BIN/hitabc" eval "$OUT/guard.json" --scenario Guard --seeds "$SEEDS" --first-seed 7000 -q \
    -o "$OUT/eval-guard"
"$BIN/hitabc" eval "$OUT/guard.json" --scenario Picket --seeds "$SEEDS" --first-seed 7000 -q \
    -o "$OUT/eval-picket"
