// The rig worker's jobs (imported by web/worker.js; the page starts a worker of its own for
// rigging, web/rigging.js): rigging a plain head with `Rigger` of the rig worker's own wasm
// (fatpad-rig.js + fatpad-rig_bg.wasm, crates/fatpad-rig-web: the pipeline of `fatpad rig`;
// the page's wasm does not carry it). The head's bytes arrive once, with
// "rigOpen"; the template (the default face, its fat pads and landmarks) is fetched from the
// page's origin the first time.
//
// Messages in:
//   { id, type: "rigOpen", jsUrl, wasmUrl, baseUrl, bytes: Uint8Array, name, mesh? }   (jsUrl, wasmUrl: fatpad-rig.js, fatpad-rig_bg.wasm;
//          mesh: the index of the glTF mesh to rig, else the one with the most triangles)
//        → { vertexCount, triangles: Uint32Array, positions: Float64Array, landmarks: [{ name, position, vertex }],
//            meshes: [{ index, name, triangles }], mesh }   (the file's meshes, the index of the one proposed)
//          (positions and landmarks in the template's frame: +Y up, +Z front, metres)
//   { id, type: "rigMesh", mesh }   another mesh of the same file (its bytes kept from rigOpen) → as rigOpen;
//          when it fails (no head in that mesh) the previous mesh stays open for rigRun; a mesh
//          proposed before is answered from memory
//   { id, type: "rigRun", names: [string], positions: Float64Array }   the landmarks placed by hand
//        → { glb: Uint8Array, report: string, ms }, with { id, progress, stage } on the way
// A synchronous rig cannot read messages: the page cancels by terminating this worker.

let bindings = null;
let template = null;
let rigger = null;
/** The open file: { bytes, name } (rigMesh reads another of its meshes). */
let file = null;
/** The meshes of the open file proposed so far: index → { rigger, proposal }; going back to
 * one proposes nothing again. */
const proposed = new Map();

function forget() {
  for (const p of proposed.values()) p.rigger.free();
  proposed.clear();
  rigger = null;
}

/** Reads mesh `message.mesh` (else the largest) of the open file and proposes its landmarks; the
 * previous head stays until this one is proposed. */
function open(b, t, message, post) {
  const wanted = Number.isInteger(message.mesh) ? message.mesh : undefined;
  let p = wanted === undefined ? undefined : proposed.get(wanted);
  if (!p) {
    post({ id: message.id, progress: 0, stage: "reading the head" });
    const next = new b.Rigger(file.bytes, file.name, wanted);
    try {
      next.set_template(t.face, t.fatpads, t.landmarks);
      post({ id: message.id, progress: 0, stage: "detecting the head's frame" });
      p = { rigger: next, proposal: next.propose() };
    } catch (e) {
      next.free();
      throw e;
    }
    proposed.set(next.mesh_index(), p);
  }
  rigger = p.rigger;
  // Copies: the page receives them transferred, the worker keeps its own.
  const triangles = new Uint32Array(rigger.triangles());
  const positions = p.proposal.positions.slice();
  const value = {
    vertexCount: rigger.vertex_count(),
    triangles,
    positions,
    landmarks: p.proposal.landmarks,
    meshes: rigger.meshes(),
    mesh: rigger.mesh_index(),
  };
  return { value, transfer: [triangles.buffer, positions.buffer] };
}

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
      forget();
      file = { bytes: message.bytes, name: String(message.name) };
      return open(b, t, message, post);
    }
    case "rigMesh": {
      if (!file || !bindings || !template) throw new Error("no file is open in the rig worker (send rigOpen first)");
      return open(bindings, template, message, post);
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
