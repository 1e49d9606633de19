// Boots the wasm editor, wires the page's controls and exposes `window.fatpad` for people and
// tests.
//
// Trunk's `pattern_script` (Trunk.toml) emits
//   <script type="module" src="app.js" data-fatpad-js="…" data-fatpad-wasm="…">
// instead of its inline loader, so the page runs under a CSP without 'unsafe-inline'.
// The wasm is fetched in the same mode as Trunk's `<link rel="preload" crossorigin>`, so the
// preloaded response is the one used. Every message goes into the page as text
// (textContent), never as markup; file contents only ever reach the wasm as bytes or strings.

const script = document.querySelector("script[data-fatpad-js]");
const status = document.getElementById("status");
const error = document.getElementById("error");
const $ = (id) => document.getElementById(id);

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

/** Calls `f(handle)` once the wasm is up; a thrown error is already shown in the page. */
function call(f) {
  const handle = window.fatpad.handle;
  if (!handle) return undefined;
  try {
    return f(handle);
  } catch (e) {
    fail(e?.message ?? String(e));
    throw e;
  }
}

const after = (value) => {
  refreshButtons();
  return value;
};

window.fatpad = {
  /** "WebGPU" or "WebGL2" once the GPU is up, else undefined. */
  backend: () => window.fatpad.handle?.backend(),
  /** Resolves with the backend name when the model is on screen; rejects with the message shown. */
  ready,
  /** Opens the rigged .glb at `url`; resolves when drawn, rejects with the message shown. */
  loadModel: (url) => ready.then(() => window.fatpad.handle.load_model(String(url))),
  /** The pose, `{ handles: { NAME: [dx, dy, dz] } }` (metres; `fatpad pose --pose`). */
  getPose: () => JSON.parse(call((h) => h.pose_json())),
  /** Replaces the pose (one undo step); throws, and shows why, on a bad pose. */
  setPose: (pose) => {
    try {
      return call((h) => h.set_pose_json(typeof pose === "string" ? pose : JSON.stringify(pose)));
    } finally {
      refreshButtons();
    }
  },
  /** [{ name, twin, x, y, visible, held }], x/y the skin point in CSS px (client coordinates). */
  handles: () => call((h) => h.handles()),
  /** Float32Array of the posed render-vertex positions (x, y, z per vertex). */
  positions: () => call((h) => h.positions()),
  /** Float32Array of the rest render-vertex positions. */
  restPositions: () => call((h) => h.rest_positions()),
  /** Uint32Array of the render vertices in the pad of handle `name`. */
  padVertices: (name) => call((h) => h.pad_vertices(String(name))),
  undo: () => after(call((h) => h.undo())),
  redo: () => after(call((h) => h.redo())),
  reset: () => after(call((h) => h.reset())),
  setSymmetry: (on) => {
    call((h) => h.set_symmetry(Boolean(on)));
    $("symmetry").setAttribute("aria-pressed", String(Boolean(on)));
  },
  /** Backend, frames, sizes, deform/frame ms (last and mean), manipulations, undos, seconds. */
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

// ---- controls ----

// The message sits over the top of the face: a tap dismisses it.
error.title = "Tap to dismiss";
error.addEventListener("click", () => {
  error.hidden = true;
});

/** Greys out undo / redo when there is nothing to undo / redo. */
function refreshButtons() {
  let state = [false, false];
  try {
    state = window.fatpad.handle?.can_undo_redo() ?? state;
  } catch {
    // No face open (yet): nothing to undo.
  }
  $("undo").disabled = !state[0];
  $("redo").disabled = !state[1];
}

const quietly = (f) => () => {
  try {
    f();
  } catch {
    // Shown in the page already.
  }
  refreshButtons();
};

ready.then(refreshButtons, refreshButtons);
// After the wasm's own listeners on the canvas (a drag ends in pointerup) and any setPose.
for (const event of ["pointerup", "pointercancel", "touchend"]) document.addEventListener(event, refreshButtons);

$("undo").addEventListener("click", quietly(() => window.fatpad.undo()));
$("redo").addEventListener("click", quietly(() => window.fatpad.redo()));
$("reset").addEventListener("click", quietly(() => window.fatpad.reset()));
$("symmetry").addEventListener(
  "click",
  quietly(() => window.fatpad.setSymmetry($("symmetry").getAttribute("aria-pressed") !== "true")),
);

document.addEventListener("keydown", (e) => {
  if (!(e.ctrlKey || e.metaKey) || e.altKey) return;
  const key = e.key.toLowerCase();
  if (key === "z" || key === "y") {
    e.preventDefault();
    quietly(() => (key === "y" || e.shiftKey ? window.fatpad.redo() : window.fatpad.undo()))();
  }
});

async function openModelFile(file) {
  const bytes = new Uint8Array(await file.arrayBuffer());
  await ready.catch(() => {});
  quietly(() => call((h) => h.open_file(bytes, file.name)))();
  refreshButtons();
}

$("open").addEventListener("click", () => $("model-file").click());
$("model-file").addEventListener("change", (e) => {
  const file = e.target.files?.[0];
  e.target.value = "";
  if (file) openModelFile(file);
});

$("import-pose").addEventListener("click", () => $("pose-file").click());
$("pose-file").addEventListener("change", async (e) => {
  const file = e.target.files?.[0];
  e.target.value = "";
  if (!file) return;
  // A pose file is a few kilobytes; anything huge is not one (and is refused as bad JSON).
  const text = file.size > 1 << 20 ? "" : await file.text();
  quietly(() => window.fatpad.setPose(text))();
});

$("export-pose").addEventListener("click", () => {
  const text = call((h) => h.pose_json());
  if (text === undefined) return;
  const url = URL.createObjectURL(new Blob([text + "\n"], { type: "application/json" }));
  const a = document.createElement("a");
  a.href = url;
  a.download = "pose.json";
  a.click();
  setTimeout(() => URL.revokeObjectURL(url), 1000);
});

// Drag and drop a rigged .glb anywhere on the page.
document.addEventListener("dragover", (e) => {
  if ([...(e.dataTransfer?.types ?? [])].includes("Files")) {
    e.preventDefault();
    document.body.classList.add("dragover");
  }
});
document.addEventListener("dragleave", () => document.body.classList.remove("dragover"));
document.addEventListener("drop", (e) => {
  document.body.classList.remove("dragover");
  const file = e.dataTransfer?.files?.[0];
  if (file) {
    e.preventDefault();
    openModelFile(file);
  }
});
