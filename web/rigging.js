// Rigging your own head in the page (docs/transfer.md): `Open model…` or a drop of a plain,
// unrigged .glb / .gltf / .obj opens the rig panel instead of failing. The panel shows the
// head from the front (as the template's frame puts it, found in the rig worker), the proposed
// landmarks as pins to drag with a finger or the mouse (the picture shows where each belongs),
// and "Rig" runs the pipeline of `fatpad rig` in a worker of its own (web/rigging-worker.js),
// with the stage and its progress. Until the rig is ready the open face, its pose and its undo
// history are untouched; "Cancel" stops the worker; a failure says what failed in one line.
// The rig .glb then opens like any rig file, and `File → Save rigged model` saves it, so the
// next opening computes nothing.
//
// A file with several meshes (a head with its eyes, teeth, hair) rigs the one with the most
// triangles, as `fatpad rig` does; the panel names it in a select listing every mesh with its
// triangle count, and picking another proposes that one (a pick that is no head says so in
// the panel and the previous mesh stays). The other meshes stay in the rig file as they were.
//
// `window.fatpad.rigging` (for tests and people): { state, lastRun, runs, landmarks(), pin(name),
// movePin(name, x, y), meshes(), mesh, pickMesh(index), rig(), cancel() }; `lastRun.maxProgressGapMs`
// is the longest wait for a progress report (Rig click to result) and `lastRun.maxProgressGapAt`
// the reports around it.

/** Short labels of the template's landmarks (docs/landmarks.md): where each belongs. */
const WHERE = {
  browLeft: "the face's left brow, its middle",
  browRight: "the face's right brow, its middle",
  nasion: "top of the nose, between the eyes",
  eyeOuterLeft: "left eye, outer corner",
  eyeInnerLeft: "left eye, inner corner",
  eyeInnerRight: "right eye, inner corner",
  eyeOuterRight: "right eye, outer corner",
  noseTip: "tip of the nose",
  alarLeft: "left nostril wing",
  alarRight: "right nostril wing",
  mouthCornerLeft: "left mouth corner",
  mouthCornerRight: "right mouth corner",
  upperLip: "upper lip, its middle",
  lowerLip: "lower lip, its middle",
  chin: "tip of the chin",
  earTopLeft: "top of the left ear",
  earTopRight: "top of the right ear",
};

const $ = (id) => document.getElementById(id);

class RigClient {
  #worker;
  #next = 1;
  #pending = new Map();

  constructor(url) {
    this.#worker = new Worker(url, { type: "module" });
    this.#worker.addEventListener("message", (e) => {
      const d = e.data;
      const p = this.#pending.get(d?.id);
      if (!p) return;
      if ("progress" in d) return p.onProgress?.(d.stage, d.progress);
      this.#pending.delete(d.id);
      if (d.ok) p.resolve(d.value);
      else p.reject(new Error(d.error));
    });
    this.#worker.addEventListener("error", (e) => {
      e.preventDefault();
      this.#fail(new Error(`the rig worker failed: ${e.message || "it could not start"}`));
    });
  }

  request(message, transfer = [], onProgress = null) {
    const id = this.#next++;
    return new Promise((resolve, reject) => {
      this.#pending.set(id, { resolve, reject, onProgress });
      this.#worker.postMessage({ id, ...message }, transfer);
    });
  }

  /** False once the worker has died (its error event) or was terminated. */
  alive = true;

  #fail(error) {
    this.alive = false;
    for (const p of this.#pending.values()) p.reject(error);
    this.#pending.clear();
  }

  terminate() {
    this.#worker.terminate();
    this.#fail(new Error("cancelled"));
  }
}

/** A front view of the head on a 2D canvas: orthographic, painter's order, Lambert shading. */
class FrontView {
  constructor(canvas, positions, triangles) {
    this.canvas = canvas;
    this.p = positions;
    this.t = triangles;
    const front = [];
    for (let i = 0; i < triangles.length; i += 3) {
      const [a, b, c] = [triangles[i], triangles[i + 1], triangles[i + 2]];
      const n = this.#normal(a, b, c);
      // Every triangle, back to front (painter's order): a head wound inside out still shows.
      front.push({ a, b, c, shade: Math.abs(n[2]), depth: positions[3 * a + 2] + positions[3 * b + 2] + positions[3 * c + 2] });
    }
    front.sort((u, v) => u.depth - v.depth);
    this.front = front;
    // Frame the whole head, with a margin.
    let [x0, x1, y0, y1] = [Infinity, -Infinity, Infinity, -Infinity];
    for (const f of front) {
      for (const v of [f.a, f.b, f.c]) {
        x0 = Math.min(x0, positions[3 * v]);
        x1 = Math.max(x1, positions[3 * v]);
        y0 = Math.min(y0, positions[3 * v + 1]);
        y1 = Math.max(y1, positions[3 * v + 1]);
      }
    }
    this.box = { x0, x1, y0, y1 };
  }

  #normal(a, b, c) {
    const p = this.p;
    const u = [p[3 * b] - p[3 * a], p[3 * b + 1] - p[3 * a + 1], p[3 * b + 2] - p[3 * a + 2]];
    const v = [p[3 * c] - p[3 * a], p[3 * c + 1] - p[3 * a + 1], p[3 * c + 2] - p[3 * a + 2]];
    const n = [u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]];
    const l = Math.hypot(...n) || 1;
    return n.map((x) => x / l);
  }

  /** Canvas px (CSS) of a template-frame point. */
  toScreen([x, y]) {
    return [(x - this.ox) * this.k, (this.oy - y) * this.k];
  }

  draw() {
    const canvas = this.canvas;
    const w = canvas.clientWidth;
    const h = canvas.clientHeight;
    const dpr = window.devicePixelRatio || 1;
    canvas.width = Math.round(w * dpr);
    canvas.height = Math.round(h * dpr);
    const { x0, x1, y0, y1 } = this.box;
    this.k = 0.92 * Math.min(w / (x1 - x0), h / (y1 - y0));
    this.ox = (x0 + x1) / 2 - w / (2 * this.k);
    this.oy = (y0 + y1) / 2 + h / (2 * this.k);
    const g = canvas.getContext("2d");
    g.setTransform(dpr, 0, 0, dpr, 0, 0);
    g.fillStyle = "#20242b";
    g.fillRect(0, 0, w, h);
    const p = this.p;
    for (const f of this.front) {
      const s = Math.round(70 + 170 * f.shade);
      g.fillStyle = `rgb(${s}, ${Math.round(s * 0.86)}, ${Math.round(s * 0.78)})`;
      g.beginPath();
      const [ax, ay] = this.toScreen([p[3 * f.a], p[3 * f.a + 1]]);
      const [bx, by] = this.toScreen([p[3 * f.b], p[3 * f.b + 1]]);
      const [cx, cy] = this.toScreen([p[3 * f.c], p[3 * f.c + 1]]);
      g.moveTo(ax, ay);
      g.lineTo(bx, by);
      g.lineTo(cx, cy);
      g.closePath();
      g.fill();
      g.strokeStyle = g.fillStyle;
      g.lineWidth = 0.5;
      g.stroke();
    }
  }

  /** The frontmost surface point under canvas px (x, y), template frame; null off the head. */
  pick(x, y) {
    const p = this.p;
    const wx = x / this.k + this.ox;
    const wy = this.oy - y / this.k;
    let best = null;
    for (const f of this.front) {
      const ax = p[3 * f.a], ay = p[3 * f.a + 1];
      const bx = p[3 * f.b], by = p[3 * f.b + 1];
      const cx = p[3 * f.c], cy = p[3 * f.c + 1];
      const d = (by - cy) * (ax - cx) + (cx - bx) * (ay - cy);
      if (d === 0) continue;
      const l1 = ((by - cy) * (wx - cx) + (cx - bx) * (wy - cy)) / d;
      const l2 = ((cy - ay) * (wx - cx) + (ax - cx) * (wy - cy)) / d;
      const l3 = 1 - l1 - l2;
      if (l1 < 0 || l2 < 0 || l3 < 0) continue;
      const z = l1 * p[3 * f.a + 2] + l2 * p[3 * f.b + 2] + l3 * p[3 * f.c + 2];
      if (!best || z > best[2]) best = [wx, wy, z];
    }
    return best;
  }
}

/**
 * Installs the rig panel. `api`: { fatpad, fail, openRig(bytes, name), download, jsUrl } (jsUrl:
 * the page's wasm-bindgen glue, for `model_rig_state`).
 * Returns { offer(bytes, name) }: true when the file is a plain head the panel takes.
 */
export function installRigging(api) {
  const { fatpad, fail, openRig, download } = api;
  const panel = $("rig-panel");
  const canvas = $("rig-view");
  const pins = $("rig-pins");
  const line = $("rig-progress");
  const where = $("rig-where");
  const rigButton = $("rig-run");
  const meshRow = $("rig-mesh-row");
  const meshSelect = $("rig-mesh");
  const panelError = $("rig-error");
  const state = {
    state: "idle", // idle | proposing | placing | rigging
    name: "",
    client: null,
    view: null,
    landmarks: [], // { name, position: [x, y, z], moved }
    meshes: [], // the file's meshes: { index, name, triangles }
    mesh: 0, // the index of the one proposed
    runs: 0,
    lastRun: null,
    opened: 0,
    rigName: null, // the file name Save rigged model gives the rig made here
    stale: false, // whether the open file's own rig was stale (it is rigged again for that)
  };
  let bindings = null;

  const setLine = (text) => {
    line.textContent = text;
  };

  function close() {
    state.client?.terminate();
    state.client = null;
    state.view = null;
    state.state = "idle";
    panel.hidden = true;
    pins.replaceChildren();
    meshRow.hidden = true;
    panelError.hidden = true;
  }

  function failed(what, e) {
    const message = `Could not rig “${state.name}” (${what}): ${e?.message ?? e}. The open face is unchanged.`;
    close();
    fail(message);
  }

  function placePins() {
    const view = state.view;
    for (const el of pins.children) {
      const l = state.landmarks.find((m) => m.name === el.dataset.name);
      const [x, y] = view.toScreen(l.position);
      el.style.left = `${x}px`;
      el.style.top = `${y}px`;
      el.classList.toggle("moved", l.moved);
    }
  }

  function showWhere(l) {
    where.textContent = l ? `${l.name}: ${WHERE[l.name] ?? l.name}` : "Drag a pin where it belongs (see the picture).";
  }

  function makePins() {
    pins.replaceChildren();
    state.landmarks.forEach((l) => {
      const el = document.createElement("button");
      el.type = "button";
      el.className = "rig-pin";
      el.dataset.name = l.name;
      const label = document.createElement("span");
      label.textContent = l.name;
      el.append(label);
      el.title = `${l.name}: ${WHERE[l.name] ?? ""}`;
      el.setAttribute("aria-label", el.title);
      el.addEventListener("pointerdown", (e) => {
        if (state.state !== "placing") return;
        e.preventDefault();
        // Pins' 44 px targets overlap where landmarks crowd (nose, mouth): the touch takes the
        // pin whose centre is nearest, not the one drawn on top.
        const pin = nearestPin(e.clientX, e.clientY) ?? el;
        pin.setPointerCapture(e.pointerId);
        pin.classList.add("held");
        showWhere(state.landmarks.find((m) => m.name === pin.dataset.name));
      });
      el.addEventListener("pointermove", (e) => {
        if (!el.hasPointerCapture(e.pointerId)) return;
        const r = canvas.getBoundingClientRect();
        movePin(l.name, e.clientX - r.left, e.clientY - r.top);
      });
      const up = (e) => {
        if (el.hasPointerCapture(e.pointerId)) el.releasePointerCapture(e.pointerId);
        el.classList.remove("held");
      };
      el.addEventListener("pointerup", up);
      el.addEventListener("pointercancel", up);
      el.addEventListener("focus", () => showWhere(l));
      pins.append(el);
    });
    placePins();
  }

  /** The pin element whose centre is nearest to client px (x, y). */
  function nearestPin(x, y) {
    let best = null;
    let bestD = Infinity;
    for (const p of pins.children) {
      const r = p.getBoundingClientRect();
      const d = Math.hypot(r.left + r.width / 2 - x, r.top + r.height / 2 - y);
      if (d < bestD) [best, bestD] = [p, d];
    }
    return best;
  }

  /** Moves a pin to the head's surface under canvas px (x, y); false when off the head. */
  function movePin(name, x, y) {
    const l = state.landmarks.find((m) => m.name === name);
    const hit = l && state.view?.pick(x, y);
    if (!hit) return false;
    l.position = hit;
    l.moved = true;
    placePins();
    return true;
  }

  async function start(bytes, name) {
    close();
    $("error").hidden = true;
    state.name = name;
    state.state = "proposing";
    state.opened += 1;
    panel.hidden = false;
    $("rig-title").textContent = `Rig “${name}”`;
    rigButton.disabled = true;
    meshSelect.disabled = true;
    setLine("Reading the head…");
    showWhere(null);
    const client = new RigClient(new URL("worker.js", document.baseURI).href);
    state.client = client;
    try {
      const copy = bytes.slice();
      const head = await client.request(
        {
          type: "rigOpen",
          // The rig worker's own wasm (crates/fatpad-rig-web), not the page's.
          jsUrl: new URL("fatpad-rig.js", document.baseURI).href,
          wasmUrl: new URL("fatpad-rig_bg.wasm", document.baseURI).href,
          baseUrl: document.baseURI,
          bytes: copy,
          name,
        },
        [copy.buffer],
        (stage) => setLine(`${stage[0].toUpperCase()}${stage.slice(1)}…`),
      );
      if (state.client !== client) return;
      show(head);
    } catch (e) {
      if (state.client === client) failed("no head found", e);
    }
  }

  const meshLabel = (m) => `${m.name} · ${m.triangles.toLocaleString("en")} triangles`;

  /** The worker's proposal for one mesh of the file: the picture, the pins, the mesh choice. */
  function show(head) {
    state.landmarks = head.landmarks.map((l) => ({ name: l.name, position: Array.from(l.position), moved: false }));
    state.meshes = Array.from(head.meshes ?? [], (m) => ({ index: m.index, name: String(m.name), triangles: m.triangles }));
    state.mesh = head.mesh ?? 0;
    // Mesh names reach the page as option text only (textContent).
    meshSelect.replaceChildren(
      ...state.meshes.map((m) => {
        const o = document.createElement("option");
        o.value = String(m.index);
        o.textContent = meshLabel(m);
        return o;
      }),
    );
    meshSelect.value = String(state.mesh);
    meshSelect.disabled = false;
    meshRow.hidden = state.meshes.length < 2;
    state.view = new FrontView(canvas, head.positions, head.triangles);
    state.view.draw();
    makePins();
    state.state = "placing";
    rigButton.disabled = false;
    const of = state.meshes.length > 1 ? ` (mesh “${state.meshes.find((m) => m.index === state.mesh)?.name}”)` : "";
    // A stale rig is rigged again: say why its own rig is not used.
    const stale = state.stale ? `Its rig no longer fits the file (an editor renumbered it), so it is rigged again. ` : "";
    setLine(`${stale}${head.vertexCount} vertices${of}. Check the pins, then Rig.`);
  }

  /** Proposes mesh `index` of the open file instead; when it is no head, the panel says so in
   * one line and keeps the mesh it had. */
  async function pickMesh(index) {
    if (state.state !== "placing") throw new Error("no head is waiting to be rigged");
    const client = state.client;
    const was = state.mesh;
    const picked = state.meshes.find((m) => m.index === index);
    if (!picked) throw new Error(`no mesh #${index} in “${state.name}”`);
    if (index === was) return;
    state.state = "proposing";
    rigButton.disabled = true;
    meshSelect.disabled = true;
    panelError.hidden = true;
    setLine(`Reading mesh “${picked.name}”…`);
    try {
      const head = await client.request({ type: "rigMesh", mesh: index }, [], (stage) =>
        setLine(`${stage[0].toUpperCase()}${stage.slice(1)}…`),
      );
      if (state.client !== client) return;
      show(head);
    } catch (e) {
      if (state.client !== client) return;
      if (!client.alive) return failed("no head found", e);
      const keep = state.meshes.find((m) => m.index === was);
      panelError.textContent =
        `Could not rig mesh “${picked.name}” of “${state.name}” (no head found): ${e?.message ?? e}. ` +
        `The open face is unchanged; the panel keeps “${keep?.name}”.`;
      panelError.hidden = false;
      meshSelect.value = String(was);
      meshSelect.disabled = false;
      state.state = "placing";
      rigButton.disabled = false;
      setLine("Check the pins, then Rig.");
    }
  }

  async function rig() {
    if (state.state !== "placing") throw new Error("no head is waiting to be rigged");
    const client = state.client;
    const moved = state.landmarks.filter((l) => l.moved);
    const positions = new Float64Array(moved.flatMap((l) => l.position));
    state.state = "rigging";
    rigButton.disabled = true;
    meshSelect.disabled = true;
    panelError.hidden = true;
    panel.classList.add("busy");
    const started = performance.now();
    let last = started;
    let gap = 0;
    // Where the longest gap was: the reports before and after it (percent of the whole run).
    let at = "start";
    let gapAt = "";
    const stages = [];
    try {
      const result = await client.request(
        { type: "rigRun", names: moved.map((l) => l.name), positions },
        [positions.buffer],
        (stage, fraction) => {
          const now = performance.now();
          const here = `${stage} ${(100 * fraction).toFixed(1)} %`;
          if (now - last > gap) [gap, gapAt] = [now - last, `${at} → ${here}`];
          [last, at] = [now, here];
          if (stages.at(-1) !== stage) stages.push(stage);
          setLine(`Rigging: ${stage} · ${Math.round(100 * fraction)} %`);
        },
      );
      if (state.client !== client) return;
      if (performance.now() - last > gap) [gap, gapAt] = [performance.now() - last, `${at} → the rig file`];
      const report = JSON.parse(result.report);
      state.runs += 1;
      state.lastRun = { workerMs: result.ms, wallMs: performance.now() - started, maxProgressGapMs: gap, maxProgressGapAt: gapAt, stages, report };
      const label = `${state.name.replace(/\.(glb|gltf|obj)$/i, "")}.rig.glb`;
      const opened = openRig(result.glb, label);
      if (!opened) throw new Error("the rig file did not open");
      state.rigName = label;
      close();
      const rms = Number(report.residual_rms_mm).toFixed(2);
      const fused = report.fused?.length ? `; ${report.fused.length} pads kept fixed (no opening)` : "";
      $("status").textContent =
        `Rigged “${state.name}”: ${report.handles.length} handles, fit ${rms} mm RMS, ` +
        `${(result.ms / 1000).toFixed(1)} s${fused}. File → Save rigged model keeps it.`;
    } catch (e) {
      if (state.client !== client) return;
      // The worker answered (the rig failed, e.g. a mesh that is no face): the panel stays
      // with its head and pins, so another mesh or other pins can be tried; a dead worker closes it.
      if (!client.alive) return failed("rigging failed", e);
      const several = state.meshes.length > 1;
      const mesh = several ? `mesh “${state.meshes.find((m) => m.index === state.mesh)?.name}” of ` : "";
      panelError.textContent = `Could not rig ${mesh}“${state.name}” (rigging failed): ${e?.message ?? e}. The open face is unchanged.`;
      panelError.hidden = false;
      state.state = "placing";
      rigButton.disabled = false;
      meshSelect.disabled = false;
      setLine(several ? "Pick the face mesh, check the pins, then Rig." : "Check the pins, then Rig.");
    } finally {
      panel.classList.remove("busy");
    }
  }

  rigButton.addEventListener("click", () => rig().catch(() => {}));
  meshSelect.addEventListener("change", () => pickMesh(Number(meshSelect.value)).catch(() => {}));
  $("rig-cancel").addEventListener("click", () => {
    const was = state.state;
    close();
    if (was === "rigging") $("status").textContent = "Rigging cancelled; the open face is unchanged.";
  });
  $("save-rig").addEventListener("click", () => {
    try {
      const bytes = fatpad.handle?.model_bytes();
      if (!bytes) throw new Error("no model is open");
      download(bytes, state.rigName ?? "rig.glb", "model/gltf-binary");
    } catch (e) {
      fail(`Could not save the rigged model: ${e?.message ?? e}`);
    }
  });
  // Redrawn whenever the picture's box changes: the window, or the panel's error line and mesh
  // choice coming and going above it.
  new ResizeObserver(() => {
    if (!state.view) return;
    state.view.draw();
    placePins();
  }).observe(canvas);

  fatpad.rigging = {
    get state() {
      return state.state;
    },
    get runs() {
      return state.runs;
    },
    get opened() {
      return state.opened;
    },
    get lastRun() {
      return state.lastRun;
    },
    /** [{ name, position: [x, y, z] template frame, moved }] */
    landmarks: () => state.landmarks.map((l) => ({ ...l, position: [...l.position] })),
    /** The pin of landmark `name`: its centre in client px. */
    pin: (name) => {
      const el = [...pins.children].find((e) => e.dataset.name === name);
      if (!el) return null;
      const r = el.getBoundingClientRect();
      return { x: r.left + r.width / 2, y: r.top + r.height / 2 };
    },
    movePin,
    /** The file's meshes, `[{ index, name, triangles }]` (several: the panel offers a choice). */
    meshes: () => state.meshes.map((m) => ({ ...m })),
    /** The index of the mesh proposed (rigged by `rig()`). */
    get mesh() {
      return state.mesh;
    },
    pickMesh,
    rig,
    cancel: () => $("rig-cancel").click(),
  };

  return {
    /** Takes `bytes` when they are a plain head (no fatpad rig): opens the rig panel. */
    async offer(bytes, name) {
      bindings ??= await import(api.jsUrl);
      const rig = bindings.model_rig_state(bytes, name);
      if (rig === "working") {
        state.rigName = name;
        return false;
      }
      state.stale = rig === "stale";
      start(bytes, name);
      return true;
    },
  };
}
