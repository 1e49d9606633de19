// The rig worker's jobs (imported by web/worker.js; the page starts a worker of its own for
// rigging, web/rigging.js): rigging a plain head with `Rigger` of the rig worker's own wasm
// (fatpad-rig.js + fatpad-rig_bg.wasm, crates/fatpad-rig-web: the pipeline of `fatpad rig`;
// the page's wasm does not carry it). The head's bytes arrive once, with
// "rigOpen"; the template (the default face, its fat pads and landmarks) is fetched from the
// page's origin the first time.
//
// Messages in:
//   { id, type: "rigOpen", jsUrl, wasmUrl, baseUrl, bytes: Uint8Array, name }   (jsUrl, wasmUrl: fatpad-rig.js, fatpad-rig_bg.wasm)
//        → { vertexCount, triangles: Uint32Array, positions: Float64Array, landmarks: [{ name, position, vertex }] }
//          (positions and landmarks in the template's frame: +Y up, +Z front, metres)
//   { id, type: "rigRun", names: [string], positions: Float64Array }   the landmarks placed by hand
//        → { glb: Uint8Array, report: string, ms }, with { id, progress, stage } on the way
// A synchronous rig cannot read messages: the page cancels by terminating this worker.

let bindings = null;
let template = null;
let rigger = null;

async function glue(jsUrl, wasmUrl) {
  if (bindings) return bindings;
  try {
    const b = await import(jsUrl);
    await b.default({ module_or_path: wasmUrl });
    bindings = b;
  } catch (e) {
    throw new Error(`cannot load the wasm module (${jsUrl}): ${e?.message ?? e}`);
  }
  return bindings;
}

async function fetchTemplate(baseUrl) {
  if (template) return template;
  const get = async (path) => {
    const url = new URL(path, baseUrl).href;
    const response = await fetch(url);
    if (!response.ok) throw new Error(`cannot fetch the template's ${path} (HTTP ${response.status})`);
    return response;
  };
  const [face, fatpads, landmarks] = await Promise.all([
    get("public/face.glb").then((r) => r.arrayBuffer()),
    get("public/templates/hm08/fatpads.json").then((r) => r.text()),
    get("public/templates/hm08/landmarks.json").then((r) => r.text()),
  ]);
  template = { face: new Uint8Array(face), fatpads, landmarks };
  return template;
}

/** Runs one rig job; `post` sends a message to the page. Returns `{ value, transfer }`. */
export async function rigJob(message, post) {
  switch (message.type) {
    case "rigOpen": {
      if (!(message.bytes instanceof Uint8Array)) throw new Error("rigOpen: bytes must be a Uint8Array");
      const [b, t] = await Promise.all([glue(message.jsUrl, message.wasmUrl), fetchTemplate(message.baseUrl)]);
      post({ id: message.id, progress: 0, stage: "reading the head" });
      rigger?.free();
      rigger = null;
      const next = new b.Rigger(message.bytes, String(message.name));
      next.set_template(t.face, t.fatpads, t.landmarks);
      post({ id: message.id, progress: 0, stage: "detecting the head's frame" });
      const proposal = next.propose();
      rigger = next;
      const triangles = new Uint32Array(next.triangles());
      const value = { vertexCount: next.vertex_count(), triangles, positions: proposal.positions, landmarks: proposal.landmarks };
      return { value, transfer: [triangles.buffer, proposal.positions.buffer] };
    }
    case "rigRun": {
      if (!rigger) throw new Error("no head is open in the rig worker (send rigOpen first)");
      const names = Array.from(message.names ?? [], String);
      const positions = Float64Array.from(message.positions ?? []);
      const started = performance.now();
      const result = rigger.rig(names, positions, (stage, fraction) => {
        post({ id: message.id, progress: fraction, stage });
        return false;
      });
      const ms = performance.now() - started;
      return { value: { glb: result.glb, report: result.report, ms }, transfer: [result.glb.buffer] };
    }
    default:
      throw new Error(`unknown rig job ${JSON.stringify(message.type)}`);
  }
}
