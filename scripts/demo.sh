#!/usr/bin/env bash
# The main job on the shipped example: validate -> compile -> train -> run the column
# formation with 10 Mids -> plot and metrics. Steps not yet built are skipped with a note.
set -euo pipefail
BIN=${1:-.venv/bin}
OUT=${2:-out}
mkdir -p "$OUT"
SPEC=specs/formations/formations.hitab
"$BIN/hitabc" validate "$SPEC"
if "$BIN/hitabc" compile --help >/dev/null 2>&1; then
    "$BIN/hitabc" compile "$SPEC" -o "$OUT/formations.json"
fi
