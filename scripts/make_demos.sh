#!/usr/bin/env bash
# Regenerate the shipped demonstrations (specs/formations/demos/) with the scripted trainer,
# bottom-up as the paper trains: the individual behaviors in the column formation, each
# formation's controller behaviors in that formation. Mid=3 throughout, as in the paper.
set -euo pipefail
BIN=${1:-.venv/bin}
OUT=${2:-specs/formations/demos}
TRAINER=specs/formations/trainer/formations.hitab
mkdir -p "$OUT"
jobs=()
for b in AlignFront GotoAvoid CircleAvoid CircleNegAvoid MoveAwaySome KeepDistance \
         MoveBetweenAvoid SpreadBetween AlignLike FinishLine; do
    jobs+=("$b Column")
done
jobs+=("AlignTailCol Column" "FormCol Column" "AlignTailRow Row" "FormRow Row"
       "AlignTailEchL EchelonLeft" "FormEchL EchelonLeft"
       "AlignTailEchR EchelonRight" "FormEchR EchelonRight")
printf '%s\n' "${jobs[@]}" | xargs -P "${JOBS:-2}" -L 1 bash -c \
    '"$0"/hitabc demonstrate '"$TRAINER"' -b "$1" -e "$2" --agents Mid=3 --episodes 3 \
        --rounds 6 --steps 1500 -o '"$OUT"'/"$1".csv' "$BIN"
