#!/usr/bin/env bash
# The objective evaluation of docs/evaluation.md, end to end: builds fatpad
# (release), bakes the default face's rig, fits every reference expression with
# Fat Pad cages and with one plain GC cage, and writes docs/evaluation.md and
# docs/evaluation/*.png.
#
# Needs cargo and python3 (venv + pip: numpy, matplotlib for the pictures).
# Environment: FATPAD_EVAL_VENV (default target/evaluate-venv),
# FATPAD_EVAL_DIR (scratch, default target/evaluate), PICTURES=0 to skip pictures,
# STUDY_ONLY=1 to run only the scripted-person study and print its figures
# (target/evaluate/study.json; docs untouched); STUDY_ARGS="--reach 0.04" with
# STUDY_ONLY=1 passes a candidate rig setting to the Fat Pad studies (docs/rig-candidates.md).
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/../.." && pwd)"
cd "$ROOT"
VENV="${FATPAD_EVAL_VENV:-$ROOT/target/evaluate-venv}"
WORK="${FATPAD_EVAL_DIR:-$ROOT/target/evaluate}"
mkdir -p "$WORK"
cargo build --release -p fatpad-cli
FATPAD="$ROOT/target/release/fatpad"
"$FATPAD" bake public/face.glb -o "$WORK/rig.glb"
"$FATPAD" bake public/face.glb --falloff quadratic --field green --movable-falloff 0 --no-jaw -o "$WORK/rig-paper.glb"
if [ ! -x "$VENV/bin/python" ]; then
    python3 -m venv "$VENV"
fi
"$VENV/bin/pip" install --quiet "numpy==2.4.6" "matplotlib==3.11.2"
"$VENV/bin/python" scripts/evaluate/evaluate.py --fatpad "$FATPAD" --rig "$WORK/rig.glb" --rig-paper "$WORK/rig-paper.glb" --work "$WORK" \
    --template scripts/evaluate/evaluation.md.in --out docs/evaluation.md --pictures docs/evaluation \
    ${PICTURES:+--no-pictures-if-zero "$PICTURES"} ${STUDY_ONLY:+--study-only} ${STUDY_ARGS:+--study-args "$STUDY_ARGS"}
