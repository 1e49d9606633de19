// The editor's compute worker (a module worker, created by web/compute.js): runs the heavy
// computations of the same wasm module as the page — the plain-GC baseline's dense Green
// coordinates, the fit of a pose to the reference, the distance to the reference and its
// per-vertex map — so the page keeps drawing.
//
// Messages in:
//   { id, type: "init", jsUrl, wasmUrl, rig: Uint8Array }   load the glue and the wasm (once), read the rig
//   { id, type: "gc" }                                      build (or reuse) the plain-GC baseline
//   { id, type: "setReference", positions: Float64Array }   welded x, y, z of the reference
//   { id, type: "measure", positions: Float64Array }        welded x, y, z of the posed face
//   { id, type: "fit", mode: "fatpad" | "gc" }              fit a pose to the reference
//   { id, type: "study", mode, drags }                      the scripted person's drags (Replay)
//   { id, type: "crashForTests", during: "gc" | "fit" }     tests only: the next such job panics
//                                                           in the wasm halfway (a real trap)
//   { id, type: "libraryGlb", library: string }             the library .glb of a library file
//   { id, type: "arkit", pose: string }                     ARKit weights of a pose file
//   { id, type: "rigOpen" | "rigMesh" | "rigRun", … }        rigging a plain head (web/rigging-worker.js)
// Messages out:
//   { id, progress }                      a fraction in [0, 1] (gc, fit)
//   { id, ok: true, value }               init: { vertexCount }; gc: the baseline's parts (typed
//                                         arrays, transferred); setReference: undefined;
//                                         measure: [rms, max, map] metres, map a Float32Array
//                                         per welded vertex (transferred); fit: the pose JSON string;
//                                         libraryGlb: Uint8Array (transferred); arkit:
//                                         { weights: { NAME: w }, residual_rms_mm, … }
//   { id, ok: false, error, fatal }       error: a readable message; fatal: the wasm trapped
//                                         (a panic), this worker is unusable and must be replaced
//
// Requests run one at a time in arrival order. A second "init" (another model opened) replaces
// the computation state: the reference and the baseline are gone.

import { rigJob } from "./rigging-worker.js";

let glue = null; // the wasm-bindgen module, once loaded
let glueUrl = null;
let compute = null;
let crashed = null; // the message of a fatal error, once there was one
let queue = Promise.resolve();
let crashDuring = null; // tests only: the job type whose next run panics halfway

self.addEventListener("message", (event) => {
  const message = event.data;
  queue = queue.then(() => handle(message));
});

function describe(e) {
  if (e instanceof Error) return e.message || e.name;
  return String(e);
}

/** Posts `{ id, progress }` at most every half percent, and always the end. */
function progressOf(id, type) {
  let last = -1;
  return (fraction) => {
    const f = Number(fraction);
    if (crashDuring === type && f > 0) {
      crashDuring = null;
      // Re-enters the wasm and panics there: the trap unwinds through the running job.
      glue.Compute.panic_for_tests();
    }
    if (f >= 1 || f - last >= 0.005) {
      last = f;
      self.postMessage({ id, progress: f });
    }
  };
}

function ready() {
  if (crashed) throw new Error(`the compute worker crashed earlier (${crashed})`);
  if (!compute) throw new Error("no model is loaded in the compute worker (send init first)");
  return compute;
}

async function init(message) {
  if (crashed) throw new Error(`the compute worker crashed earlier (${crashed})`);
  if (!(message.rig instanceof Uint8Array)) throw new Error("init: rig must be a Uint8Array");
  if (!glue) {
    let bindings;
    try {
      bindings = await import(message.jsUrl);
      await bindings.default({ module_or_path: message.wasmUrl });
    } catch (e) {
      throw new Error(`cannot load the wasm module (${message.jsUrl}): ${describe(e)}`);
    }
    glue = bindings;
    glueUrl = message.jsUrl;
  } else if (message.jsUrl !== glueUrl) {
    throw new Error(`this worker runs ${glueUrl}; start a new worker for ${message.jsUrl}`);
  }
  const next = new glue.Compute(message.rig);
  const old = compute;
  compute = next;
  old?.free();
  return { value: { vertexCount: next.vertex_count() } };
}

function run(message) {
  switch (message?.type) {
    case "init":
      return init(message);
    case "gc": {
      const parts = ready().gc_baseline(progressOf(message.id, "gc"));
      const transfer = ["cageVertices", "cageTriangles", "handleVertex", "phi", "psi"].map((k) => parts[k].buffer);
      return { value: parts, transfer };
    }
    case "setReference":
      ready().set_reference(message.positions);
      return { value: undefined };
    case "measure": {
      const [rms, max, map] = ready().measure(message.positions);
      return { value: [rms, max, map], transfer: [map.buffer] };
    }
    case "fit":
      return { value: ready().fit(String(message.mode), progressOf(message.id, "fit")) };
    case "study":
      return { value: ready().study(String(message.mode), Number(message.drags), progressOf(message.id, "study")) };
    case "crashForTests":
      crashDuring = String(message.during);
      return { value: undefined };
    case "libraryGlb": {
      const bytes = ready().library_glb(String(message.library));
      return { value: bytes, transfer: [bytes.buffer] };
    }
    case "arkit":
      return { value: ready().arkit_weights(String(message.pose)) };
    case "rigOpen":
    case "rigRun":
    case "rigMesh":
      return rigJob(message, (m) => self.postMessage(m)); // web/rigging-worker.js
    default:
      throw new Error(`unknown request type ${JSON.stringify(message?.type)}`);
  }
}

/** The panic message of the wasm instance, if it panicked (it is unusable then). */
function panicked() {
  try {
    return glue?.Compute?.panic_message?.() ?? null;
  } catch {
    return "the wasm instance is broken";
  }
}

async function handle(message) {
  const id = message?.id;
  try {
    const { value, transfer } = await run(message);
    // A panic inside a callback (progress) may have been swallowed on its way out: the result
    // of a job during which the instance panicked is not trusted.
    const panic = panicked();
    if (panic) throw new WebAssembly.RuntimeError(panic);
    self.postMessage({ id, ok: true, value }, transfer ?? []);
  } catch (e) {
    // A trap (a Rust panic aborts as `unreachable`) leaves the instance unusable.
    const panic = panicked();
    const fatal = e instanceof WebAssembly.RuntimeError || panic !== null;
    let error = describe(e);
    if (fatal) {
      error = `the computation crashed: ${panic ?? error}`;
      crashed = error;
      compute = null;
    }
    self.postMessage({ id, ok: false, error, fatal });
  }
}
