#!/usr/bin/env bash
# Record held-out demonstrations (specs/formations/heldout/): fresh sessions of the scripted
# trainer for the same behaviors as scripts/make_demos.sh, from a seed the shipped
# demonstrations never used (4000, in the demonstration seeds of docs/results.md; the shipped
# sessions place theirs from 0 to about 1,600), in training mode only (one round: the trainer's rules
# drive and every switch is a sample, as a new human session would be, none skipped). `hitabc score` and
# tests/test_score.py measure the trained library on them.
set -euo pipefail
HERE=$(dirname "$0")
EPISODES=4 TRAINING_EPISODES= FEW_TRAINING= LEAN= COVER=0 BEFORE=--no-before ROUNDS=1 LONG_ROUNDS=1 SEED=4000 \
    exec bash "$HERE/make_demos.sh" "${1:-.venv/bin}" "${2:-specs/formations/heldout}"
