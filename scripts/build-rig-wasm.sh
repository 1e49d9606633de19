#!/usr/bin/env sh
# Trunk post-build hook (Trunk.toml): the rig worker's wasm module (crates/fatpad-rig-web), a
# module of its own so the editor's page does not ship the rigging code. Writes
# fatpad-rig.js + fatpad-rig_bg.wasm beside the page (web/rigging-worker.js loads them on demand).
set -eu
out="${TRUNK_STAGING_DIR:?run by trunk}"
profile="${TRUNK_PROFILE:-release}"
case "$profile" in release) cargo_profile=wasm-release ;; *) cargo_profile=dev ;; esac
dir=$([ "$cargo_profile" = dev ] && echo debug || echo "$cargo_profile")
cargo build --quiet --profile "$cargo_profile" --target wasm32-unknown-unknown -p fatpad-rig-web
wasm-bindgen --target web --no-typescript --out-dir "$out" --out-name fatpad-rig \
  "target/wasm32-unknown-unknown/$dir/fatpad_rig_web.wasm"
