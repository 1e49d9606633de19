#!/usr/bin/env bash
# Regenerates public/rig.glb, the default face's baked rig that the browser editor opens:
# `fatpad bake` of public/face.glb with the default template (deterministic, under a second).
# Run it again whenever public/face.glb, the template or the bake changes.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/../.."
cargo run --quiet --release -p fatpad-cli -- bake public/face.glb -o public/rig.glb
echo "wrote public/rig.glb ($(du -h public/rig.glb | cut -f1))"
