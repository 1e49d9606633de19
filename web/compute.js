// The page's side of the compute worker (web/worker.js): one promise per request, progress
// callbacks, readable errors. The worker is a module worker loaded from this origin (the page's
// CSP, `script-src 'self' 'wasm-unsafe-eval'`, is also its worker-src): no blob: or data: URL.
//
//   const compute = new ComputeClient(new URL("worker.js", import.meta.url));
//   await compute.init(jsUrl, wasmUrl, rigBytes);     // again whenever another model is opened
//                                                     // ({ transfer: true }: hands rigBytes over)
//   const parts = await compute.gcBaseline((f) => …); // { cageVertices, cageTriangles, handleVertex, phi, psi }
//   await compute.setReference(weldedXyz);            // Float64Array, the rig's welded order
//   const [rms, max, map] = await compute.measure(posedWeldedXyz); // map: Float32Array per vertex
//   const poseJson = await compute.fit("fatpad" | "gc", (f) => …);
//   const glb = await compute.libraryGlb(libraryJson);  // Uint8Array
//   const { weights, residual_rms_mm } = await compute.arkitWeights(poseJson);
//
// Requests run in the worker one at a time, in call order. `measure` is meant to be called on
// every pose change: while one is running, only the latest further call is kept; the calls it
// replaced resolve with its result (the distance of the newer pose).

/** Absolute form of `url`, relative to the page (a worker resolves relative URLs against itself). */
function absolute(url) {
  const base = globalThis.document?.baseURI ?? globalThis.location?.href;
  return new URL(String(url), base).href;
}

export class ComputeClient {
  #workerUrl;
  #worker = null;
  #nextId = 1;
  /** id → { resolve, reject, onProgress } */
  #pending = new Map();
  #measuring = false;
  /** The measure waiting for the running one: { positions, waiters: [{ resolve, reject }] }. */
  #nextMeasure = null;

  /** `workerUrl`: web/worker.js as served (same origin); defaults to worker.js beside this file. */
  constructor(workerUrl = new URL("worker.js", import.meta.url)) {
    this.#workerUrl = absolute(workerUrl);
  }

  /**
   * Loads the wasm in the worker (first call) and reads the rig from `rigBytes` (the rigged
   * .glb the page opened): copied, the caller keeps it; with `{ transfer: true }` its buffer
   * is moved to the worker instead (no copy; the caller's array is emptied). `jsUrl` and `wasmUrl` are the page's
   * wasm-bindgen glue and wasm (app.js's `data-fatpad-js` / `data-fatpad-wasm`); `wasmUrl` may
   * also be a compiled `WebAssembly.Module`. Calling it again (another model) replaces the
   * worker's state: reference and baseline are dropped. Resolves with `{ vertexCount }`.
   */
  init(jsUrl, wasmUrl, rigBytes, { transfer = false } = {}) {
    try {
      if (!this.#worker) this.#start();
    } catch (e) {
      return Promise.reject(e);
    }
    this.#dropNextMeasure(new Error("superseded: another model was opened"));
    const rig = rigBytes instanceof Uint8Array ? rigBytes : new Uint8Array(rigBytes);
    const wasm = typeof wasmUrl === "string" || wasmUrl instanceof URL ? absolute(wasmUrl) : wasmUrl;
    const whole = rig.byteOffset === 0 && rig.byteLength === rig.buffer.byteLength;
    return this.#request({ type: "init", jsUrl: absolute(jsUrl), wasmUrl: wasm, rig }, transfer && whole ? [rig.buffer] : []);
  }

  /**
   * The plain-GC baseline of the rig (built once per model, then cached in the worker):
   * `{ cageVertices: Float64Array, cageTriangles: Uint32Array, handleVertex: Uint32Array,
   * phi: Float64Array, psi: Float64Array }`, the arguments of `GcBaseline::from_parts`.
   */
  gcBaseline(onProgress) {
    return this.#request({ type: "gc" }, [], onProgress);
  }

  /** Sets the reference: welded positions (x, y, z per vertex, metres), copied to the worker. */
  setReference(positions) {
    const copy = Float64Array.from(positions);
    return this.#request({ type: "setReference", positions: copy }, [copy.buffer]);
  }

  /**
   * `[rms, max, map]`: the symmetric RMS and maximum Hausdorff distances of the posed face
   * (welded x, y, z) to the reference, metres, as `fatpad fit` reports them, and the distance
   * map (a Float32Array, per welded vertex its distance to the reference's surface, metres).
   * Coalesced (see above).
   */
  measure(positions) {
    const copy = Float64Array.from(positions);
    return new Promise((resolve, reject) => {
      if (this.#nextMeasure) {
        this.#nextMeasure.positions = copy;
        this.#nextMeasure.waiters.push({ resolve, reject });
      } else if (this.#measuring) {
        this.#nextMeasure = { positions: copy, waiters: [{ resolve, reject }] };
      } else {
        this.#sendMeasure({ positions: copy, waiters: [{ resolve, reject }] });
      }
    });
  }

  /** Fits a pose to the reference; resolves with the pose JSON (`{"handles": {…}}`). */
  fit(mode, onProgress) {
    return this.#request({ type: "fit", mode: String(mode) }, [], onProgress);
  }

  /**
   * The scripted person of `fatpad study` on the reference: resolves with `{ rest, drags:
   * [{ handle, kept, rms, pose }], pose, rms, max }` (metres, pose JSON strings).
   */
  study(mode, drags, onProgress) {
    return this.#request({ type: "study", mode: String(mode), drags: Number(drags) }, [], onProgress);
  }

  /** Whether the worker is up (false after a crash or `terminate`: call `init` again). */
  get running() {
    return this.#worker !== null;
  }

  /** Tests only: the next `gc` or `fit` job (`during`) panics in the wasm halfway. */
  crashForTests(during) {
    return this.#request({ type: "crashForTests", during: String(during) });
  }

  /** The face with every expression of a library file (JSON text) as a named morph target and
   * animation: the .glb bytes (Uint8Array). */
  libraryGlb(libraryJson) {
    return this.#request({ type: "libraryGlb", library: String(libraryJson) });
  }

  /** The ARKit weights of a pose file (JSON text): `{ weights: { NAME: w in [0, 1] },
   * residual_rms_mm, residual_max_mm, pose_rms_mm }`, the closest mix of the face's expression units. */
  arkitWeights(poseJson) {
    return this.#request({ type: "arkit", pose: String(poseJson) });
  }

  /** Stops the worker; pending requests reject. A later `init` starts a new one. */
  terminate() {
    this.#stop(new Error("the compute worker was stopped"));
  }

  #start() {
    let worker;
    try {
      worker = new Worker(this.#workerUrl, { type: "module" });
    } catch (e) {
      throw new Error(`cannot start the compute worker (${this.#workerUrl}): ${e?.message ?? e}`);
    }
    worker.addEventListener("message", (event) => this.#receive(worker, event.data));
    worker.addEventListener("error", (event) => {
      // A script that failed to load, or an exception outside a request: the worker is lost.
      event.preventDefault();
      const why = event.message || `could not load ${this.#workerUrl}`;
      if (this.#worker === worker) this.#stop(new Error(`the compute worker failed: ${why}`));
    });
    worker.addEventListener("messageerror", () => {
      if (this.#worker === worker) this.#stop(new Error("the compute worker sent a message that cannot be read"));
    });
    this.#worker = worker;
  }

  #stop(error) {
    const worker = this.#worker;
    this.#worker = null;
    worker?.terminate();
    const pending = [...this.#pending.values()];
    this.#pending.clear();
    for (const p of pending) p.reject(error);
    this.#dropNextMeasure(error);
  }

  #dropNextMeasure(error) {
    const next = this.#nextMeasure;
    this.#nextMeasure = null;
    for (const w of next?.waiters ?? []) w.reject(error);
  }

  #receive(worker, data) {
    if (worker !== this.#worker) return;
    const p = this.#pending.get(data?.id);
    if (!p) return;
    if ("progress" in data) {
      try {
        p.onProgress?.(data.progress);
      } catch (e) {
        console.error("compute progress callback:", e);
      }
      return;
    }
    this.#pending.delete(data.id);
    if (data.ok) {
      p.resolve(data.value);
    } else {
      const error = new Error(String(data.error ?? "the computation failed"));
      p.reject(error);
      // The wasm instance trapped: everything else pending fails too; the next init starts afresh.
      if (data.fatal) this.#stop(error);
    }
  }

  #request(message, transfer = [], onProgress = undefined) {
    if (!this.#worker) {
      return Promise.reject(new Error("the compute worker is not running (call init first)"));
    }
    const id = this.#nextId++;
    return new Promise((resolve, reject) => {
      this.#pending.set(id, { resolve, reject, onProgress });
      try {
        this.#worker.postMessage({ ...message, id }, transfer);
      } catch (e) {
        this.#pending.delete(id);
        reject(new Error(`cannot send ${message.type} to the compute worker: ${e?.message ?? e}`));
      }
    });
  }

  #sendMeasure(batch) {
    this.#measuring = true;
    // The next batch goes out before this one's callers resume, so a call they make then is
    // not mistaken for one that arrived while this batch was running.
    const next = () => {
      this.#measuring = false;
      const queued = this.#nextMeasure;
      this.#nextMeasure = null;
      if (queued) this.#sendMeasure(queued);
    };
    this.#request({ type: "measure", positions: batch.positions }, [batch.positions.buffer]).then(
      (value) => {
        next();
        for (const w of batch.waiters) w.resolve(value);
      },
      (error) => {
        next();
        for (const w of batch.waiters) w.reject(error);
      },
    );
  }
}
