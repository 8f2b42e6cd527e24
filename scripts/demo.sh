#!/usr/bin/env bash
# The main job on the shipped example: validate -> compile -> train from the shipped
# demonstrations -> run the column formation with 10 Mids -> plot and metrics.
set -euo pipefail
BIN=${1:-.venv/bin}
OUT=${2:-out}
mkdir -p "$OUT"
SPEC=specs/formations/formations.hitab
set -x
"$BIN/hitabc" validate "$SPEC"
"$BIN/hitabc" compile "$SPEC" -o "$OUT/formations.json"
"$BIN/hitabc" train "$OUT/formations.json" --demos specs/formations/demos -o "$OUT/trained.json"
"$BIN/hitabc" run "$OUT/trained.json" --behavior Column --agents Head=1,Tail=1,Mid=10 \
    --steps 3000 --seed 1 --plot "$OUT/column.png" --trace "$OUT/column.csv" --trace-every 10 -q
{ set +x; } 2>/dev/null
echo "plot: $OUT/column.png   trace: $OUT/column.csv"
