#!/usr/bin/env bash
# Record held-out demonstrations (specs/formations/heldout/): fresh sessions of the scripted
# trainer, from seeds the shipped demonstrations never used, in training mode only (the
# trainer's rules drive and every switch is a sample, as a new human session would be).
# `hitabc score` and tests/test_trained_behaviors.py measure the trained library on them.
set -euo pipefail
BIN=${1:-.venv/bin}
OUT=${2:-specs/formations/heldout}
TRAINER=specs/formations/trainer/formations.hitab
mkdir -p "$OUT"
jobs=()
jobs+=("GotoAvoid GoHome 1" "AlignFront FaceHome 1")
for b in CircleAvoid CircleNegAvoid MoveAwaySome KeepDistance MoveBetweenAvoid SpreadBetween \
         AlignLike FinishLine; do
    jobs+=("$b Column")
done
jobs+=("AlignTailCol Column" "FormCol Column" "AlignTailRow Row" "FormRow Row"
       "AlignTailEchL EchelonLeft" "FormEchL EchelonLeft"
       "AlignTailEchR EchelonRight" "FormEchR EchelonRight"
       "LineAssoc ColumnThenAssoc")
printf '%s\n' "${jobs[@]}" | xargs -P "${JOBS:-2}" -L 1 bash -c \
    '"$0"/hitabc demonstrate '"$TRAINER"' -b "$1" -e "$2" --agents "${3:-Mid=3}" \
        --episodes 4 --rounds 1 --steps 1500 --seed 1000 -o '"$OUT"'/"$1".csv' "$BIN"
