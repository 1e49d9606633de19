// Boots the wasm editor, wires the page's controls and exposes `window.fatpad` for people and
// tests.
//
// Trunk's `pattern_script` (Trunk.toml) emits
//   <script type="module" src="app.js" data-fatpad-js="…" data-fatpad-wasm="…">
// instead of its inline loader, so the page runs under a CSP without 'unsafe-inline'.
// The wasm is fetched in the same mode as Trunk's `<link rel="preload" crossorigin>`, so the
// preloaded response is the one used. Every message goes into the page as text
// (textContent), never as markup; file contents only ever reach the wasm as bytes or strings.

import { ComputeClient } from "./compute.js";
import { copyShareLink, shareLink } from "./share.js";
import { watchLongPress } from "./tablet.js";
import { installLibrary } from "./library.js";
import { installRigging } from "./rigging.js";
import { animateReplay, REPLAY_DRAGS } from "./replay.js";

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
  const exports = await bindings.default({ module_or_path: fetch(wasmUrl, { mode: "cors", credentials: "same-origin" }) });
  wasmMemory = exports?.memory ?? null;
  const handle = new bindings.WebHandle();
  const canvas = document.getElementById("viewport");
  return { handle, started: handle.start(canvas, status, error) };
}

/** The wasm instance's memory (for `fatpad.memory()`). */
let wasmMemory = null;
/** `fatpad.events`: "change" events, `detail` the kinds ("pose", "history", "figures",
 * "mode", "model", "gpu"). */
const events = new EventTarget();

/** The wasm says what changed (instead of the page polling): its canvas sends a bubbling
 * `fatpad-change` event, `detail` the kinds. Refresh what depends on them. */
function changed(kinds) {
  const list = Array.from(kinds);
  if (list.includes("history") || list.includes("model")) refreshButtons();
  if (list.includes("figures")) figuresSoon();
  if (list.includes("mode")) {
    try {
      $("mode").setAttribute("aria-pressed", String(window.fatpad.handle?.mode() === "gc"));
    } catch {
      // No face open.
    }
  }
  if (list.includes("pose") || list.includes("mode")) measureSoon();
  events.dispatchEvent(new CustomEvent("change", { detail: list }));
}

document.addEventListener("fatpad-change", (e) => changed(e.detail));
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
  loadModel: (url) =>
    ready.then(async () => {
      await window.fatpad.handle.load_model(String(url));
      modelOpened();
    }),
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
  propBounds: () => call((h) => h.prop_bounds()),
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
  /** Colours the skin: "skin", "pads" (pad map), "heat" (displacement heat map) or
   * "distance" (to the reference). */
  setView: (name) => {
    const view = String(name);
    call((h) => h.set_view(view));
    $("view").value = view;
    $("legend").hidden = view !== "heat" && view !== "distance";
    $("legend-max").textContent = view === "distance" ? "4 mm" : "8 mm";
  },
  /** Shows or hides the cage wireframe. */
  setCage: (on) => {
    call((h) => h.set_cage_visible(Boolean(on)));
    $("cage").setAttribute("aria-pressed", String(Boolean(on)));
  },
  /** "fatpad" or "gc"; "gc" first computes the dense coordinates in the worker (progress in
   * the page). Resolves once the face is drawn with that deformation. */
  setMode: (mode) => setMode(String(mode)),
  mode: () => call((h) => h.mode()),
  /** The posed face as .glb or .obj bytes ("glb" | "obj"), baked; `{ asTarget: NAME }` (.glb
   * only): the rest face with the pose as a morph target NAME of weight 1. */
  exportMesh: (format, { asTarget } = {}) =>
    asTarget === undefined
      ? call((h) => h.export_mesh(String(format)))
      : call((h) => h.export_glb_as_target(String(asTarget))),
  /** [{ id, label, group }]: the reference expressions on offer. */
  references: () => call((h) => h.references()),
  /** Chooses a reference by id ("" for none); resolves with [rms, max] metres, or null. */
  setReference: (id) => chooseReference(String(id)),
  /** Uses a mesh file (bytes, name) of the face's topology as the reference; like setReference. */
  setReferenceFile: (bytes, name) => chooseReferenceFile(bytes, String(name)),
  /** The last measured [rms, max] symmetric Hausdorff distance to the reference, metres. */
  referenceDistance: () => reference.distance,
  /** Resolves once the distance of the current pose to the reference is measured. */
  measureReference: () => measureNow(),
  /** Fits the pose to the reference in the worker and applies it as one undo step; resolves
   * with the new [rms, max]. */
  autoPose: () => autoPose(),
  /** Replays the scripted person of `fatpad study` on the reference (Replay button): resolves
   * with `{ study, shown, distance }` once the drags are shown, the whole replay one undo
   * step. `dragMs` sets the time of one drag, `drags` their number (10). */
  replay: (options) => replay(options),
  /** "change" events from the wasm: `detail` lists what changed ("pose", "history", "mode",
   * "model", "gpu"). */
  events,
  /** The address of this page showing the current pose (`#p1=…`, exact offsets). */
  shareLink: () => shareLink(call((h) => h.share_fragment())),
  /** Applies the pose of a share link (a URL or its fragment) as one undo step; throws, and
   * shows why, on a damaged link or one made on another face. */
  openShareLink: (link) => after(call((h) => h.apply_share_fragment(new URL(String(link), location.href).hash))),
  /** The largest model file the page opens, bytes. */
  maxModelBytes: () => call((h) => h.max_model_bytes()),
  /** { wasmBytes, jsHeapBytes }: the wasm memory's size and (Chromium) the used JS heap. */
  memory: () => ({ wasmBytes: wasmMemory?.buffer.byteLength ?? 0, jsHeapBytes: performance.memory?.usedJSHeapSize ?? null }),
  /** Tests only: destroys the WebGPU device, as a driver reset would. */
  loseDeviceForTests: () => call((h) => h.lose_device_for_tests()),
  /** Tests only: hands in plain-GC coordinates whose first row overflows (a damaged baseline). */
  damageGcForTests: async () => {
    const parts = await (await worker()).gcBaseline();
    parts.phi.fill(Number.MAX_VALUE, 0, parts.cageVertices.length / 3);
    call((h) => h.set_gc_baseline(parts.cageVertices, parts.cageTriangles, parts.handleVertex, parts.phi, parts.psi));
  },
  /** Tests only: the worker's next "gc" or "fit" job panics halfway. */
  crashWorkerForTests: async (during) => (await worker()).crashForTests(during),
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

/** The button opens the file input; `use(file)` gets the file picked (the input is cleared, so
 * the same file can be picked again). */
function pickFile(button, input, use) {
  $(button).addEventListener("click", () => $(input).click());
  $(input).addEventListener("change", (e) => {
    const file = e.target.files?.[0];
    e.target.value = "";
    if (file) use(file);
  });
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

// ---- the worker: plain-GC coordinates, reference distance, auto-pose ----

let compute = null;
/** The model the worker holds (stats().model), or -1. */
let computeModel = -1;

/** The worker, holding the open model (started on demand; restarted for another model, or
 * after it crashed, with the reference handed in again). */
async function worker() {
  await ready;
  const model = window.fatpad.stats().model;
  if (compute?.running && computeModel === model) return compute;
  const restart = compute !== null && computeModel === model;
  compute?.terminate();
  compute = new ComputeClient(new URL("worker.js", document.baseURI).href);
  computeModel = model;
  // The rig file's bytes come out of the wasm memory once and are moved (not copied) to the
  // worker, whose wasm reads its own rig from them.
  await compute.init(
    new URL(script.dataset.fatpadJs, document.baseURI).href,
    new URL(script.dataset.fatpadWasm, document.baseURI).href,
    call((h) => h.model_bytes()),
    { transfer: true },
  );
  if (restart && reference.positions) await compute.setReference(reference.positions);
  return compute;
}

/** Runs `job` with a progress line in the status bar; errors are shown and rethrown. */
async function withProgress(label, job) {
  const line = $("progress-line");
  const show = (fraction) => {
    line.textContent = `${label} ${Math.round(Math.max(0, Math.min(1, fraction)) * 100)} %`;
  };
  show(0);
  line.hidden = false;
  try {
    return await job(show);
  } catch (e) {
    fail(`${label.replace(/…$/, "")} failed: ${e?.message ?? e}`);
    throw e;
  } finally {
    line.hidden = true;
  }
}

let gcPending = null;
async function ensureGc() {
  if (call((h) => h.has_gc())) return;
  const model = window.fatpad.stats().model;
  gcPending ??= withProgress("Computing plain-GC coordinates…", async (progress) => {
    const client = await worker();
    const parts = await client.gcBaseline(progress);
    if (window.fatpad.stats().model !== model) throw new Error("another model was opened");
    call((h) => h.set_gc_baseline(parts.cageVertices, parts.cageTriangles, parts.handleVertex, parts.phi, parts.psi));
  }).finally(() => {
    gcPending = null;
  });
  await gcPending;
}

async function setMode(mode) {
  $("mode").disabled = true;
  try {
    if (mode === "gc") await ensureGc();
    call((h) => h.set_mode(mode));
  } finally {
    $("mode").disabled = false;
    const gc = call((h) => h.mode()) === "gc";
    $("mode").setAttribute("aria-pressed", String(gc));
    measureSoon();
  }
}

/** The chosen reference: `ready` once the worker has it (measuring before would fail). */
const reference = { id: "", ready: false, distance: null, measuring: null, measuredAt: -1, generation: 0, positions: null };

function showDistance() {
  const text = $("reference-rms");
  if (!reference.id) {
    text.textContent = "Choose a reference.";
  } else if (!reference.distance) {
    text.textContent = "Measuring…";
  } else {
    const [rms, max] = reference.distance.map((m) => (m * 1000).toFixed(3));
    text.textContent = `RMS ${rms} mm · max ${max} mm`;
  }
  text.dataset.rms = reference.distance ? String(reference.distance[0]) : "";
  $("auto-pose").disabled = !reference.id || autoPosing || replaying;
  $("replay").disabled = !reference.id || autoPosing;
  $("view").querySelector('option[value="distance"]').disabled = !reference.id;
  if (!reference.id && $("view").value === "distance") {
    try {
      window.fatpad.setView("skin");
    } catch {
      // Shown in the page already.
    }
  }
}

/** Measures the current pose against the reference (one request at a time, latest pose). */
async function measureNow() {
  if (!reference.id || !reference.ready) return null;
  while (reference.measuring) await reference.measuring.catch(() => {});
  const deforms = window.fatpad.stats().deforms;
  const generation = reference.generation;
  reference.measuring = (async () => {
    const client = await worker();
    const [rms, max, map] = await client.measure(call((h) => h.welded_positions()));
    if (generation === reference.generation) {
      reference.distance = [rms, max];
      reference.measuredAt = deforms;
      // The distance view's colours: measured in the worker, shown by the wasm.
      call((h) => h.set_distance_map(map));
      showDistance();
    }
    return [rms, max];
  })();
  try {
    return await reference.measuring;
  } finally {
    reference.measuring = null;
    // The pose may have changed while this one was measured: measure the latest.
    if (generation === reference.generation) measureSoon();
  }
}

/** Re-measures after a pose change, at most one request in flight. */
function measureSoon() {
  if (!reference.id || !reference.ready || reference.measuring) return;
  const deforms = window.fatpad.stats().deforms;
  if (deforms === reference.measuredAt) return;
  measureNow().catch((e) => fail(`Could not measure the distance to the reference: ${e?.message ?? e}`));
}

async function useReference(id, positions) {
  reference.generation += 1;
  const generation = reference.generation;
  reference.id = id;
  reference.ready = false;
  reference.distance = null;
  reference.positions = Float64Array.from(positions);
  showDistance();
  const client = await worker();
  await client.setReference(positions);
  if (generation !== reference.generation) return null;
  reference.ready = true;
  return measureNow();
}

async function chooseReference(id) {
  $("reference").value = id;
  if (!id) {
    call((h) => h.clear_reference());
    reference.generation += 1;
    reference.id = "";
    reference.ready = false;
    reference.distance = null;
    showDistance();
    return null;
  }
  return useReference(id, call((h) => h.set_reference(id)));
}

async function chooseReferenceFile(bytes, name) {
  const positions = call((h) => h.set_reference_file(bytes, name));
  const select = $("reference");
  let option = select.querySelector("option[data-file]");
  if (!option) {
    option = document.createElement("option");
    option.dataset.file = "";
    select.append(option);
  }
  option.value = `file:${name}`;
  option.textContent = name;
  select.value = option.value;
  return useReference(option.value, positions);
}

let autoPosing = false;
async function autoPose() {
  if (!reference.id) throw new Error("choose a reference first");
  autoPosing = true;
  showDistance();
  const bar = $("auto-progress");
  bar.hidden = false;
  try {
    const mode = call((h) => h.mode());
    const pose = await withProgress("Auto-pose…", async (progress) => {
      const client = await worker();
      return client.fit(mode, (f) => {
        bar.value = f;
        progress(f);
      });
    });
    window.fatpad.setPose(pose);
    return await measureNow();
  } finally {
    autoPosing = false;
    bar.hidden = true;
    showDistance();
  }
}

let replaying = false;
let replayStop = false;
async function replay({ dragMs, drags = REPLAY_DRAGS } = {}) {
  if (!reference.id) throw new Error("choose a reference first");
  if (replaying) throw new Error("a replay is running");
  const model = window.fatpad.stats().model;
  replaying = true;
  replayStop = false;
  $("replay").setAttribute("aria-pressed", "true");
  $("replay").textContent = "Stop";
  showDistance();
  const line = $("progress-line");
  let begun = false;
  let reopened = false;
  const onModel = () => {
    reopened = true;
  };
  document.addEventListener("fatpad:model-opened", onModel);
  try {
    const mode = call((h) => h.mode());
    const study = await withProgress("Replay…", async (progress) => (await worker()).study(mode, drags, progress));
    if (window.fatpad.stats().model !== model) throw new Error("another model was opened");
    call((h) => h.replay_begin());
    begun = true;
    line.hidden = false;
    const shown = await animateReplay(study, {
      show: (pose) => call((h) => h.replay_show(pose)),
      say: (text) => {
        line.textContent = text;
      },
      stopped: () => replayStop || reopened,
      dragMs,
    });
    return { study, shown, distance: await measureNow() };
  } finally {
    document.removeEventListener("fatpad:model-opened", onModel);
    if (begun) quietly(() => call((h) => h.replay_end()))();
    line.hidden = true;
    replaying = false;
    $("replay").setAttribute("aria-pressed", "false");
    $("replay").textContent = "Replay";
    showDistance();
  }
}

function fillReferences() {
  const combinations = $("reference-combinations");
  const units = $("reference-units");
  combinations.replaceChildren();
  units.replaceChildren();
  for (const { id, label, group } of window.fatpad.references()) {
    const option = document.createElement("option");
    option.value = id;
    option.textContent = label;
    (group === "combination" ? combinations : units).append(option);
  }
  $("reference").querySelector("option[data-file]")?.remove();
  $("reference").value = "";
  reference.positions = null;
  reference.generation += 1;
  reference.id = "";
  reference.ready = false;
  reference.distance = null;
  showDistance();
  $("mode").setAttribute("aria-pressed", "false");
}

/** After any model opened: the reference list is the new model's; views re-applied. */
function modelOpened() {
  try {
    fillReferences();
    window.fatpad.setView($("view").value);
    window.fatpad.setCage($("cage").getAttribute("aria-pressed") === "true");
  } catch {
    // Shown in the page already.
  }
  document.dispatchEvent(new Event("fatpad:model-opened"));
}
ready.then(modelOpened, () => {});

// ---- session figures, shown in the page ----

function clock(seconds) {
  const s = Math.floor(seconds);
  return `${Math.floor(s / 60)}:${String(s % 60).padStart(2, "0")}`;
}

/** The figures the wasm last reported ("figures" change) and when; the clock runs on from there. */
let figures = null;
let figuresFrame = 0;

/** Reads the figures once per animation frame however many changes a drag sends. */
function figuresSoon() {
  if (figuresFrame) return;
  figuresFrame = requestAnimationFrame(() => {
    figuresFrame = 0;
    figures = { at: performance.now(), stats: window.fatpad.stats() };
    showFigures();
  });
}

function showFigures() {
  const st = figures?.stats;
  if (st?.seconds === undefined) return;
  const seconds = st.seconds + (performance.now() - figures.at) / 1000;
  const plural = (n, word) => `${n} ${word}${n === 1 ? "" : "s"}`;
  $("figures").textContent =
    `${clock(seconds)} · ${plural(st.manipulations, "move")} · ${plural(st.undos, "undo")} · ` +
    `deform ${st.deformMs.toFixed(2)} ms · frame ${st.frameMs.toFixed(2)} ms`;
}

// The session clock ticks on its own; nothing here asks the wasm (the figures come with
// "figures" changes).
setInterval(showFigures, 1000);

// ---- controls ----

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

/** Refuses a file over the page's size limit before reading it; returns whether it may be read. */
function sizeAllowed(file, what) {
  const max = window.fatpad.handle?.max_model_bytes() ?? 64 * 2 ** 20;
  if (file.size <= max) return true;
  const mb = (n) => `${(n / 1e6).toFixed(1)} MB`;
  fail(`Could not open ${what} “${file.name}”: it is ${mb(file.size)}, larger than the ${mb(max)} this page opens`);
  return false;
}

async function openModelFile(file) {
  await ready.catch(() => {});
  if (!sizeAllowed(file, "the model")) return;
  const bytes = new Uint8Array(await file.arrayBuffer());
  // A plain head without a rig goes to the rig panel (web/rigging.js).
  if (await rigging.offer(bytes, file.name).catch(() => false)) return;
  openModelBytes(bytes, file.name);
}

/** Opens a rig file's bytes; returns whether the model changed (else the message is shown). */
function openModelBytes(bytes, name) {
  const before = window.fatpad.stats().model;
  quietly(() => call((h) => h.open_file(bytes, name)))();
  const opened = window.fatpad.stats().model !== before;
  if (opened) modelOpened();
  refreshButtons();
  return opened;
}

$("mode").addEventListener("click", () => {
  const gc = $("mode").getAttribute("aria-pressed") === "true";
  setMode(gc ? "fatpad" : "gc").catch(() => {});
});
$("view").addEventListener("change", quietly(() => window.fatpad.setView($("view").value)));
$("cage").addEventListener(
  "click",
  quietly(() => window.fatpad.setCage($("cage").getAttribute("aria-pressed") !== "true")),
);
$("reference-toggle").addEventListener("click", () => {
  const panel = $("reference-panel");
  panel.hidden = !panel.hidden;
  $("reference-toggle").setAttribute("aria-pressed", String(!panel.hidden));
});
$("reference").addEventListener("change", () => {
  const id = $("reference").value;
  if (id.startsWith("file:")) return;
  chooseReference(id).catch(() => {});
});
pickFile("reference-load", "reference-file", async (file) => {
  if (!sizeAllowed(file, "the reference")) return;
  const bytes = new Uint8Array(await file.arrayBuffer());
  chooseReferenceFile(bytes, file.name).catch(() => {
    $("reference").value = reference.id;
  });
});
$("ghost").addEventListener("click", () => {
  const on = $("ghost").getAttribute("aria-pressed") !== "true";
  quietly(() => call((h) => h.set_ghost_visible(on)))();
  $("ghost").setAttribute("aria-pressed", String(on));
});
$("auto-pose").addEventListener("click", () => autoPose().catch(() => {}));
$("replay").addEventListener("click", () => {
  if (replaying) replayStop = true;
  else replay().catch(() => {});
});

const fileMenu = $("file-menu");
function closeFileMenu() {
  fileMenu.hidden = true;
  $("file-toggle").setAttribute("aria-expanded", "false");
}
$("file-toggle").addEventListener("click", (e) => {
  e.stopPropagation();
  fileMenu.hidden = !fileMenu.hidden;
  $("file-toggle").setAttribute("aria-expanded", String(!fileMenu.hidden));
});
fileMenu.addEventListener("click", closeFileMenu);
document.addEventListener("pointerdown", (e) => {
  if (!fileMenu.hidden && !fileMenu.contains(e.target) && e.target !== $("file-toggle")) closeFileMenu();
});

function download(bytes, name, type) {
  const url = URL.createObjectURL(new Blob([bytes], { type }));
  const a = document.createElement("a");
  a.href = url;
  a.download = name;
  a.click();
  setTimeout(() => URL.revokeObjectURL(url), 1000);
}
$("export-glb").addEventListener("click", () => {
  const bytes = call((h) => h.export_mesh("glb"));
  if (bytes) download(bytes, "posed-face.glb", "model/gltf-binary");
});
$("export-glb-target").addEventListener("click", () => {
  const bytes = call((h) => h.export_glb_as_target("pose"));
  if (bytes) download(bytes, "posed-face-as-target.glb", "model/gltf-binary");
});
$("export-obj").addEventListener("click", () => {
  const bytes = call((h) => h.export_mesh("obj"));
  if (bytes) download(bytes, "posed-face.obj", "model/obj");
});

pickFile("open", "model-file", openModelFile);
pickFile("import-pose", "pose-file", async (file) => {
  // A pose file is a few kilobytes; anything huge is not one (and is refused as bad JSON).
  const text = file.size > 1 << 20 ? "" : await file.text();
  quietly(() => window.fatpad.setPose(text))();
});

$("copy-link").addEventListener("click", () => {
  quietly(() => copyShareLink(window.fatpad.shareLink()))();
});
// A link pasted into this tab's address bar changes only the fragment: apply it too.
window.addEventListener("hashchange", () => {
  if (location.hash.startsWith("#p1=")) quietly(() => window.fatpad.openShareLink(location.href))();
});
watchLongPress(document.querySelector("main"), $("handle-label"));

$("export-pose").addEventListener("click", () => {
  const text = call((h) => h.pose_json());
  if (text !== undefined) download(text + "\n", "pose.json", "application/json");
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

// The pose library panel, its File-menu exports and its `window.fatpad` methods.
installLibrary(window.fatpad, { call, fail, after, download, worker, pickFile });

// Rigging a plain head: the rig panel, its worker, File → Save rigged model.
const rigging = installRigging({
  fatpad: window.fatpad,
  fail,
  download,
  openRig: openModelBytes,
  jsUrl: new URL(script.dataset.fatpadJs, document.baseURI).href,
});
