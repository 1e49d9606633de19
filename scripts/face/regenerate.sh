#!/usr/bin/env bash
# Regenerates the default face from the pinned anny 0.6.2 wheel:
#   public/templates/hm08/{head,fatpads,landmarks}.json  (fatpad template generate: the cut, pads, landmarks)
#   public/face.glb                                      (the default face, metres)
# and validates the glb with the Khronos validator. Run from anywhere; needs
# python3 (for fetching the wheel), cargo, and node+npm for the validator.
#
#   scripts/face/regenerate.sh
#
# Environment: FATPAD_ANNY_DIR (unpacked wheel, default target/anny-0.6.2),
# FATPAD_FACE_VENV (default target/face-venv), GLTF_VALIDATOR_DIR (default /tmp/gv).
# Set RENDER=1 to also write /tmp/fatpad-face.png (needs numpy, matplotlib).
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
cd "$ROOT"
ANNY="$(scripts/face/fetch-anny.sh | tail -n 1)"
VENV="${FATPAD_FACE_VENV:-$ROOT/target/face-venv}"
GV="${GLTF_VALIDATOR_DIR:-/tmp/gv}"

cargo run --quiet --release -p fatpad-cli -- template generate --anny-dir "$ANNY"

# head.json is built into the binary (include_str!), so build again after writing it.
cargo run --quiet --release -p fatpad-cli -- face --anny-dir "$ANNY" -o public/face.glb

if [[ ! -d "$GV/node_modules/gltf-validator" ]]; then
    npm install --silent --prefix "$GV" gltf-validator
fi
NODE_PATH="$GV/node_modules" node scripts/face/validate-gltf.mjs public/face.glb

if [[ "${RENDER:-0}" == 1 ]]; then
    [[ -x "$VENV/bin/python" ]] || python3 -m venv "$VENV"
    "$VENV/bin/pip" install --quiet "numpy==2.4.6" "matplotlib==3.11.2"
    "$VENV/bin/python" scripts/face/render_face.py public/face.glb /tmp/fatpad-face.png
fi
