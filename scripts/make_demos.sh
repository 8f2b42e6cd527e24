#!/usr/bin/env bash
# Regenerate the shipped demonstrations (specs/formations/demos/) with the scripted trainer,
# bottom-up as the paper trains: GotoAvoid and AlignFront on their own (one agent going
# home), the other individual behaviors inside the column formation, each formation's
# controller behaviors in that formation. Mid=3 throughout, as in the paper.
# Each session: two training episodes, each switch with the tick before it (--before), then
# up to twenty coverage episodes that show only the trainer's rules not shown yet (--cover),
# then testing rounds of five episodes in which the trainer corrects the learner.
# Environment: EPISODES (5) a testing round, TRAINING_EPISODES (2; empty: as EPISODES),
# COVER (20), BEFORE (--before; --no-before), ROUNDS (8) at most (LONG_ROUNDS, 16, for the
# Tail's alignment), SEED (0), JOBS (2) at once, DEMO_FLAGS (more options).
set -euo pipefail
BIN=${1:-.venv/bin}
OUT=${2:-specs/formations/demos}
TRAINER=specs/formations/trainer/formations.hitab
mkdir -p "$OUT"
jobs=()
# One agent going home: cheap episodes, four times as many a round, so that a round in which
# the learner never errs (and the session stops) is not just luck (AlignFront's final turn
# lands in its 4-7 degree gap in one episode in five).
jobs+=("GotoAvoid GoHome 1 many" "AlignFront FaceHome 1 many")
for b in CircleAvoid CircleNegAvoid MoveAwaySome KeepDistance SpreadBetween \
         AlignLike; do
    jobs+=("$b Column")
done
# The Tail's alignment hinges on a narrow angle window read through two features: its
# trainer keeps correcting for up to LONG_ROUNDS rounds (default twice ROUNDS).
jobs+=("AlignTailCol Column Mid=3 long" "FormCol Column" "AlignTailRow Row Mid=3 long"
       "FormRow Row" "AlignTailEchL EchelonLeft Mid=3 long" "FormEchL EchelonLeft"
       "AlignTailEchR EchelonRight Mid=3 long" "FormEchR EchelonRight"
       "LineAssoc ColumnThenAssoc" "FinishLine SpreadDrill" "MoveBetweenAvoid LaneDrill")
ROUNDS=${ROUNDS:-8}
TRAINING=${TRAINING_EPISODES-2}
COVER=${COVER:-20}
BEFORE=${BEFORE:---before}
LONG_ROUNDS=${LONG_ROUNDS:-$((2 * ROUNDS))}
# Each job: behavior, entry, the agents (Mid=3 under a controller, a count alone), and
# "long" for more rounds or "many" for more episodes a round.
printf '%s\n' "${jobs[@]}" | xargs -P "${JOBS:-2}" -L 1 bash -c \
    'rounds='"$ROUNDS"'; [ "${4:-}" = long ] && rounds='"$LONG_ROUNDS"'
     episodes='"${EPISODES:-5}"'; [ "${4:-}" = many ] && episodes=$((4 * episodes))
     "$0"/hitabc demonstrate '"$TRAINER"' -b "$1" -e "$2" --agents "${3:-Mid=3}" \
        --episodes "$episodes" --rounds "$rounds" --steps 1500 --seed '"${SEED:-0}"' \
        '"${TRAINING:+--training-episodes $TRAINING}"' --cover '"$COVER"' '"$BEFORE"' \
        '"${DEMO_FLAGS:-}"' \
        -o '"$OUT"'/"$1".csv' "$BIN"
