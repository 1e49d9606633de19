#!/usr/bin/env sh
# Trunk post-build hook (Trunk.toml): writes fatpad-wasm.json beside the build's hashed
# wasm-bindgen glue and wasm, so pages other than index.html (the <fatpad-face> element,
# embed.html, the portfolio page) load the same files: {"js": "fatpad-web-….js", "wasm": "…_bg.wasm"}.
set -eu
cd "${TRUNK_STAGING_DIR:?run by trunk}"
js=$(ls fatpad-web-*.js | head -n 1)
wasm=$(ls fatpad-web-*_bg.wasm | head -n 1)
printf '{"js": "%s", "wasm": "%s"}\n' "$js" "$wasm" > fatpad-wasm.json
