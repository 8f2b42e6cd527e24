#!/usr/bin/env bash
# Regenerate the shipped demonstrations (specs/formations/demos/) with the scripted trainer,
# bottom-up as the paper trains: GotoAvoid and AlignFront on their own (one agent going
# home), the other individual behaviors inside the column formation, each formation's
# controller behaviors in that formation. Mid=3 throughout, as in the paper.
set -euo pipefail
BIN=${1:-.venv/bin}
OUT=${2:-specs/formations/demos}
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
# Each job: behavior, entry, and the agents (Mid=3 under a controller, a count alone).
printf '%s\n' "${jobs[@]}" | xargs -P "${JOBS:-2}" -L 1 bash -c \
    '"$0"/hitabc demonstrate '"$TRAINER"' -b "$1" -e "$2" --agents "${3:-Mid=3}" \
        --episodes '"${EPISODES:-5}"' --rounds '"${ROUNDS:-8}"' --steps 1500 -o '"$OUT"'/"$1".csv' "$BIN"
