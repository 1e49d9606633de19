// Boots the wasm viewer and exposes `window.fatpad` for people and tests.
//
// Trunk's `pattern_script` (Trunk.toml) emits
//   <script type="module" src="app.js" data-fatpad-js="…" data-fatpad-wasm="…">
// instead of its inline loader, so the page runs under a CSP without 'unsafe-inline'.
// The wasm is fetched in the same mode as Trunk's `<link rel="preload" crossorigin>`, so the
// preloaded response is the one used.

const script = document.querySelector("script[data-fatpad-js]");
const status = document.getElementById("status");
const error = document.getElementById("error");

function fail(message) {
  error.textContent = message;
  error.hidden = false;
}

async function boot() {
  if (!script) throw new Error("the page was not built by Trunk (no data-fatpad-js script)");
  const jsUrl = script.dataset.fatpadJs;
  const wasmUrl = script.dataset.fatpadWasm;
  const bindings = await import(jsUrl);
  await bindings.default({ module_or_path: fetch(wasmUrl, { mode: "cors", credentials: "same-origin" }) });
  const handle = new bindings.WebHandle();
  const canvas = document.getElementById("viewport");
  return { handle, started: handle.start(canvas, status, error) };
}

const booted = boot();
const ready = booted.then(({ started }) => started);

window.fatpad = {
  /** "WebGPU" or "WebGL2" once the GPU is up, else undefined. */
  backend: () => window.fatpad.handle?.backend(),
  /** Resolves with the backend name when the model is on screen; rejects with the message shown. */
  ready,
  /** Frame count, time to first frame (ms since navigation), mesh and canvas sizes. */
  stats: () => window.fatpad.handle?.stats() ?? {},
  /** Whether the Rust side panicked (the page then shows the message). */
  hasPanicked: () => window.fatpad.handle?.has_panicked() ?? false,
  handle: undefined,
};

booted.then(
  ({ handle }) => {
    window.fatpad.handle = handle;
  },
  (e) => fail(`fatpad could not start: ${e?.message ?? e}`),
);
// The message is already in the page; mark the rejection as handled so it is not logged twice.
ready.catch(() => {});
