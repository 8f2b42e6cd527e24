#!/usr/bin/env bash
# Regenerate the shipped demonstrations (specs/formations/demos/) with the scripted trainer,
# bottom-up as the paper trains: GotoAvoid, AlignFront and FaceAwayFrom on their own (one
# agent going home), the other individual behaviors inside the column formation or a drill
# (SpreadBetween in LineDrill, where the Tail is realigned while the Mids spread),
# each formation's controller behaviors in that formation. Mid=3 throughout, as in the paper.
# Each session: training episodes, each switch with the tick before it (--before), then
# coverage episodes that show only the trainer's rules not shown yet (--cover), then testing
# rounds of five episodes in which the trainer corrects the learner.
# The behaviors whose samples the paper counts (LineAssoc, SpreadBetween, the controllers'
# AlignTail*, Form*, FormLine and FinishLine: "few") have no training episode: coverage
# episodes show each rule once, and testing does the rest. The controllers' trainer records
# only what the learner would get wrong ("lean": --skip-known; measured: SpreadBetween and
# LineAssoc did better, or no worse, without), and lets pass a disagreement the learner makes
# good within GRACE ticks ("grace"; measured: on SpreadBetween it let the Mids of long lines
# drift off). The other behaviors keep TRAINING_EPISODES training episodes.
# Environment: EPISODES (5) a testing round, TRAINING_EPISODES (2; empty: as EPISODES),
# FEW_TRAINING (0; empty: as EPISODES) for the "few", CIRCLE_TRAINING (10), COVER (20),
# STAY (60), ONLY (a regular expression: only the behaviors it matches), BEFORE (--before;
# --no-before), GRACE (2), LEAN (--skip-known; empty: record every sample), ROUNDS (8) at
# most (LONG_ROUNDS, 16, for the Tail's alignment), SEED (0), JOBS (2) at once, DEMO_FLAGS
# (more options, every session).
set -euo pipefail
BIN=${1:-.venv/bin}
OUT=${2:-specs/formations/demos}
TRAINER=specs/formations/trainer/formations.hitab
mkdir -p "$OUT"
jobs=()
# One agent going home: cheap episodes, four times as many a round, so that a round in which
# the learner never errs (and the session stops) is not just luck (AlignFront's final turn
# lands in its 4-7 degree gap in one episode in five).
# AlignFront from CIRCLE_TRAINING starts too: its Start -> Done is a window round 0, and from
# three starts a tree learned it as 0 <= AngleTo(X) <= 19.3 (done 19 degrees off).
jobs+=("GotoAvoid GoHome 1 many" "AlignFront FaceHome 1 many,circle" "FaceAwayFrom TurnFromHome 1 many")
for b in MoveAwaySome KeepDistance AlignLike; do
    jobs+=("$b Column Mid=3 -")
done
# The Tail circles both ways only when it realigns, which LineDrill shows.
jobs+=("CircleAvoid LineDrill Mid=3 -" "CircleNegAvoid LineDrill Mid=3 -")
jobs+=("SpreadBetween LineDrill Mid=3 few")
# The Tail's alignment hinges on a narrow angle window read through one angle: its trainer
# keeps correcting for up to LONG_ROUNDS rounds (default twice ROUNDS), and shows the
# circling from CIRCLE_TRAINING starts and testing rounds of four times EPISODES ("circle",
# "many"), in the drills CircleDrill* (the alignment alone: short episodes), each run in the
# trainer's scenario of the same name ("scenario": the Tail placed all round the Head), so
# that the Tail comes to the Head from every side and the window gets samples on both sides;
# from starts on one side a tree learns the window as "from the threshold on", which stops a
# Tail that reaches the Head past it (the paper's scattered start brought the Tail from one
# side only: evaluation seeds 11003 and 11018 stopped 6-20 degrees off).
jobs+=("AlignTailCol CircleDrillCol Mid=3 long,circle,many,lean,grace,scenario" "FormCol Column Mid=3 few,lean,grace,stay"
       "FormLine LineDrill Mid=3 few,lean,grace"
       "AlignTailRow CircleDrillRow Mid=3 long,circle,many,lean,grace,scenario" "FormRow Row Mid=3 few,lean,grace,stay"
       "AlignTailEchL CircleDrillEchL Mid=3 long,circle,many,lean,grace,scenario"
       "FormEchL EchelonLeft Mid=3 few,lean,grace,stay"
       "AlignTailEchR CircleDrillEchR Mid=3 long,circle,many,lean,grace,scenario"
       "FormEchR EchelonRight Mid=3 few,lean,grace,stay"
       "LineAssoc ColumnThenAssoc Mid=3 few" "FinishLine SpreadDrill Mid=3 few,lean,grace"
       "MoveBetweenAvoid LaneDrill Mid=3 -")
ROUNDS=${ROUNDS:-8}
TRAINING=${TRAINING_EPISODES-2}
FEW_TRAINING=${FEW_TRAINING-0}
COVER=${COVER:-20}
BEFORE=${BEFORE:---before}
GRACE=${GRACE:-2}
LEAN=${LEAN---skip-known}
LONG_ROUNDS=${LONG_ROUNDS:-$((2 * ROUNDS))}
STAY=${STAY:-60}
CIRCLE_TRAINING=${CIRCLE_TRAINING:-10}
# Each job: behavior, entry, the agents (Mid=3 under a controller, a count alone), and its
# modes: "long" more rounds, "many" more episodes a round, "few", "lean" and "grace" (above),
# "scenario": the entry is a scenario of the trainer (its world and placement), "stay": the
# episode goes on STAY ticks after the formation is done, so that the trainer
# shows the controller's Done as a state to stay in (a restarted Form* whose line is formed
# goes back to Done) and corrects a learner that starts forming again.
printf '%s\n' "${jobs[@]}" | grep -E "^(${ONLY:-.*}) " | xargs -P "${JOBS:-2}" -L 1 bash -c \
    'modes=",$4,"; rounds='"$ROUNDS"'; episodes='"${EPISODES:-5}"'; training='"$TRAINING"'
     flags=""
     [[ $modes == *,long,* ]] && rounds='"$LONG_ROUNDS"'
     [[ $modes == *,many,* ]] && episodes=$((4 * episodes))
     [[ $modes == *,few,* ]] && training='"$FEW_TRAINING"'
     [[ $modes == *,circle,* ]] && training='"$CIRCLE_TRAINING"'
     [[ $modes == *,lean,* ]] && flags="'"$LEAN"'"
     [[ $modes == *,grace,* ]] && flags="$flags --grace '"$GRACE"'"
     [[ $modes == *,stay,* ]] && flags="$flags --stay '"$STAY"'"
     where="-e $2"
     [[ $modes == *,scenario,* ]] && where="--scenario $2"
     "$0"/hitabc demonstrate '"$TRAINER"' -b "$1" $where --agents "$3" \
        --episodes "$episodes" --rounds "$rounds" --steps 1500 --seed '"${SEED:-0}"' \
        ${training:+--training-episodes $training} --cover '"$COVER"' '"$BEFORE"' $flags \
        '"${DEMO_FLAGS:-}"' \
        -o '"$OUT"'/"$1".csv' "$BIN"
