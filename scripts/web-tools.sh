# Sourced by scripts/serve and scripts/build-web: installs what the web build needs when missing.
# Versions are pinned where the build depends on them (see shared TOOLCHAIN notes).

WASM_BINDGEN_VERSION=0.2.130 # must equal wasm-bindgen in Cargo.lock
TRUNK_VERSION=0.21.14        # 0.22 needs a newer rustc than stable here

repo_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$repo_root"
export PATH="$HOME/.cargo/bin:$PATH"

if ! rustup target list --installed 2>/dev/null | grep -qx wasm32-unknown-unknown; then
  echo "installing the wasm32-unknown-unknown target…" >&2
  rustup target add wasm32-unknown-unknown
fi

if [ "$(wasm-bindgen --version 2>/dev/null)" != "wasm-bindgen $WASM_BINDGEN_VERSION" ]; then
  echo "installing wasm-bindgen-cli $WASM_BINDGEN_VERSION (a few minutes)…" >&2
  # Not --locked: its lock file pins a crate version this registry lacks.
  cargo install wasm-bindgen-cli --version "$WASM_BINDGEN_VERSION"
fi

if [ "$(trunk --version 2>/dev/null)" != "trunk $TRUNK_VERSION" ]; then
  echo "installing trunk $TRUNK_VERSION (several minutes)…" >&2
  cargo install trunk --version "$TRUNK_VERSION" --locked
fi
