// <fatpad-face>: a posed fatpad face for any page, in the spirit of <model-viewer>.
//
//   <script type="module" src="https://…/fatpad-face.js"></script>
//   <fatpad-face src="rig.glb" expression="smile" camera-orbit="20deg 80deg 100%"
//                loading="lazy" poster="face.png" interactive></fatpad-face>
//
// Attributes: `src` (a rigged .glb: `fatpad bake`, or a library .glb from the editor),
// `pose` (a pose file, `{"handles": {NAME: [dx, dy, dz]}}`), `expression` (a saved
// expression of the file's pose library, else one of its expression units), `camera-orbit`
// ("θ φ r": azimuth, polar angle, radius as <model-viewer> reads them; deg/rad, % or m),
// `interactive` (drag handles, orbit, zoom; else read-only and the page scrolls through it),
// `loading` ("lazy"/"auto": start when scrolled into view or touched; "eager": at once),
// `poster` (an image shown until the face is drawn), `backend` ("webgpu" | "webgl2").
// Events: `load` (drawn), `error` (detail.message; also shown inside the element),
// `pose-change` (detail.pose, detail.source "interaction" | "api").
// Methods: `getPose()`, `setPose(pose)`; `expressions()`, `stats()` once loaded.
//
// Every element of a page shares one wasm instance (the editor's wasm, found through
// fatpad-wasm.json beside this file) and one download per `src`. Elements start only when
// scrolled near the view or touched. Each live element holds one GPU context; past MAX_LIVE,
// the one out of view longest is put to sleep (its last frame kept as its poster, its context
// released — a WebGL context explicitly, with WEBGL_lose_context, so Chromium's limit of 16
// never evicts one — its pose kept) and woken when it is scrolled back. Past HARD_LIVE (all
// of them on screen at once) the least recently used is put to sleep even in view. Shadow DOM keeps its CSS in;
// no inline script, no eval (the wasm needs 'wasm-unsafe-eval'); nothing it does throws into
// the host page.

const HERE = import.meta.url;

/** Live GPU contexts kept at most (browsers allow about 16 WebGL contexts per page). */
export const MAX_LIVE = 8;
/** Live contexts kept even when every one of them is in view (below Chromium's 16). */
export const HARD_LIVE = 12;

let glue = null;
/** The loaded wasm-bindgen module (for the panic message after a trap). */
let bindingsLoaded = null;
/** The wasm-bindgen module, loaded once per page. */
function loadGlue() {
  glue ??= (async () => {
    const manifestUrl = new URL("fatpad-wasm.json", HERE);
    const response = await fetch(manifestUrl);
    if (!response.ok) throw new Error(`cannot load ${manifestUrl} (HTTP ${response.status})`);
    const { js, wasm } = await response.json();
    const bindings = await import(new URL(js, HERE).href);
    await bindings.default({ module_or_path: new URL(wasm, HERE) });
    bindingsLoaded = bindings;
    return bindings;
  })();
  return glue;
}

const files = new Map();
/** The bytes at `url`, fetched once per page (shared by every element showing it). */
function fetchFile(url) {
  let file = files.get(url);
  if (!file) {
    file = fetch(url).then(async (r) => {
      if (!r.ok) throw new Error(`cannot load “${url}” (HTTP ${r.status} ${r.statusText})`);
      return new Uint8Array(await r.arrayBuffer());
    });
    file.catch(() => files.delete(url));
    files.set(url, file);
  }
  return file;
}

/** "θ φ r" → [yaw, pitch, distance factor] (camera-orbit of <model-viewer>: φ from the top). */
export function parseOrbit(text) {
  const parts = String(text ?? "").trim().split(/\s+/).filter(Boolean);
  const angle = (s, fallback) => {
    const m = /^(-?[\d.]+)(deg|rad)?$/.exec(s ?? "");
    if (!m) return fallback;
    const v = Number(m[1]);
    return m[2] === "rad" ? v : (v * Math.PI) / 180;
  };
  const theta = angle(parts[0], 0);
  const phi = angle(parts[1], Math.PI / 2);
  // The radius as a percentage of the distance that frames the face ("auto" and others: 100 %).
  const r = /^([\d.]+)%$/.exec(parts[2] ?? "");
  const distance = r ? Number(r[1]) / 100 : 1;
  return [theta, Math.PI / 2 - phi, distance > 0 ? distance : 1];
}

const STYLE = `
:host { display: inline-block; position: relative; width: 300px; height: 300px; overflow: hidden;
  contain: content; background: #14171c; border-radius: 8px; color: #e8e6e3;
  font: 13px/1.4 system-ui, sans-serif; }
:host([hidden]) { display: none; }
canvas { display: block; width: 100%; height: 100%; outline: none; }
:host([interactive]) canvas { touch-action: none; cursor: grab; }
.poster { position: absolute; inset: 0; width: 100%; height: 100%; object-fit: cover; }
.poster[hidden], .error[hidden], .status[hidden] { display: none; }
.handles { position: absolute; inset: 0; pointer-events: none; overflow: hidden; }
.handle { position: absolute; left: 0; top: 0; width: 6px; height: 6px; margin: -4px 0 0 -4px;
  border: 1px solid rgb(255 255 255 / 80%); border-radius: 50%; background: rgb(40 120 230 / 45%); }
.handle.held { background: #e3241b; }
.handle.away { display: none; }
.error { position: absolute; left: 8px; right: 8px; bottom: 8px; margin: 0; padding: 8px 10px;
  border-radius: 6px; background: #5c1f1f; color: #fff; overflow-wrap: anywhere; }
.status { position: absolute; left: 8px; bottom: 8px; margin: 0; padding: 2px 8px; border-radius: 4px;
  background: rgb(0 0 0 / 45%); pointer-events: none; }
`;

let sheet = null;
/** One constructed stylesheet shared by every element (CSSOM: no `style-src` needed). */
function styleFor(shadow) {
  try {
    if (!sheet) {
      sheet = new CSSStyleSheet();
      sheet.replaceSync(STYLE);
    }
    shadow.adoptedStyleSheets = [sheet];
  } catch {
    // A browser without constructable stylesheets draws the face unstyled.
  }
}

/** Elements holding a GPU context (or about to), least recently used first. */
const live = new Set();
/** Whether the wasm trapped (a Rust panic): every element then says so. */
let crashed = null;

const visibility = typeof IntersectionObserver === "function"
  ? new IntersectionObserver((entries) => {
    for (const entry of entries) entry.target._visible(entry.isIntersecting);
  }, { rootMargin: "100px" })
  : null;

export class FatpadFace extends HTMLElement {
  static observedAttributes = ["src", "pose", "expression", "camera-orbit", "interactive", "poster", "backend"];

  #view = null;
  #starting = null;
  #generation = 0;
  #visible = false;
  #pose = null; // the pose to show (JSON text) before the view is up, or while it sleeps
  #canvas;
  #poster;
  #handles;
  #error;
  #status;
  #loaded = false;
  #backend = null; // "WebGPU" | "WebGL2" of the live view
  #sleeping = false; // a sleep is waiting for its last frame
  #wake = false; // scrolled back into view while falling asleep

  constructor() {
    super();
    const shadow = this.attachShadow({ mode: "open" });
    styleFor(shadow);
    this.#poster = document.createElement("img");
    this.#poster.className = "poster";
    this.#poster.alt = "";
    this.#poster.hidden = true;
    this.#canvas = document.createElement("canvas");
    this.#canvas.setAttribute("part", "canvas");
    this.#handles = document.createElement("div");
    this.#handles.className = "handles";
    this.#error = document.createElement("p");
    this.#error.className = "error";
    this.#error.setAttribute("role", "alert");
    this.#error.hidden = true;
    this.#status = document.createElement("p");
    this.#status.className = "status";
    this.#status.hidden = true;
    shadow.append(this.#canvas, this.#poster, this.#handles, this.#status, this.#error);
    // A touch or a click starts a face that is not started yet.
    this.addEventListener("pointerdown", () => {
      this.#used();
      this.#start();
    }, { passive: true });
    this.addEventListener("focus", () => this.#start());
  }

  connectedCallback() {
    this.#showPoster();
    if (!this.hasAttribute("tabindex") && this.hasAttribute("interactive")) this.tabIndex = 0;
    if (this.getAttribute("loading") === "eager" || !visibility) this.#start();
    else visibility.observe(this);
  }

  disconnectedCallback() {
    visibility?.unobserve(this);
    this.#stop();
  }

  attributeChangedCallback(name, before, value) {
    if (before === value) return;
    try {
      switch (name) {
        case "src":
        case "interactive":
        case "backend":
          if (this.#view || this.#starting) this.#stop();
          if (this.isConnected && (this.#visible || this.getAttribute("loading") === "eager" || !visibility)) {
            this.#start();
          }
          break;
        case "poster":
          this.#showPoster();
          break;
        case "pose":
          if (value !== null) this.setPose(value, "api");
          break;
        case "expression":
          if (this.#view && value) this.#showExpression(value);
          break;
        case "camera-orbit":
          if (this.#view) this.#view.set_camera_orbit(...parseOrbit(value));
          break;
      }
    } catch (e) {
      this.#fail(e);
    }
  }

  /** Whether the face is on screen. */
  get loaded() {
    return this.#loaded;
  }

  /** The pose, `{ handles: { NAME: [dx, dy, dz] } }` (metres). */
  getPose() {
    try {
      const text = this.#view ? this.#view.pose_json() : this.#pose ?? this.getAttribute("pose");
      return text ? JSON.parse(text) : { handles: {} };
    } catch (e) {
      this.#fail(e);
      return { handles: {} };
    }
  }

  /** Shows `pose` (an object or its JSON text); a bad pose is refused with a message inside
   * the element and an `error` event, and the pose stays. Returns whether it was taken. */
  setPose(pose, source = "api") {
    const text = typeof pose === "string" ? pose : JSON.stringify(pose);
    if (!this.#view) {
      this.#pose = text;
      return true;
    }
    try {
      this.#view.set_pose_json(text);
    } catch (e) {
      this.#fail(e);
      return false;
    }
    this.#dispatch("pose-change", { pose: this.getPose(), source });
    return true;
  }

  /** The saved expressions of the file's pose library. */
  expressions() {
    return this.#view ? this.#view.expressions() : [];
  }

  /** Figures: backend, frames, firstFrameMs, frameMs, … (null before the face is up). */
  stats() {
    return this.#view ? { ...this.#view.stats(), startMs: this._startMs } : null;
  }

  /** For tests: the shown render-vertex positions and the handles' screen points. */
  positions() {
    return this.#view?.positions() ?? null;
  }

  handles() {
    return this.#view?.handles() ?? [];
  }

  _visible(on) {
    this.#visible = on;
    if (on) {
      this.#used();
      if (this.#sleeping) this.#wake = true;
      this.#start();
    }
  }

  /** Moves this element to the recently used end of `live`. */
  #used() {
    if (live.delete(this)) live.add(this);
  }

  #showPoster() {
    const poster = this.getAttribute("poster");
    if (poster && !this.#loaded) {
      this.#poster.src = new URL(poster, document.baseURI).href;
      this.#poster.hidden = false;
    } else {
      this.#poster.hidden = true;
    }
  }

  #dispatch(type, detail) {
    try {
      this.dispatchEvent(new CustomEvent(type, { detail, bubbles: true, composed: true }));
    } catch {
      // A listener's exception is the host page's, not ours.
    }
  }

  #fail(e) {
    let message = e?.message ?? String(e);
    if (e instanceof WebAssembly.RuntimeError) {
      let panic = null;
      try {
        panic = bindingsLoaded?.FaceView.panic_message() ?? null;
      } catch {
        // The instance is broken; the trap's message will do.
      }
      crashed ??= panic ?? message;
      message = `fatpad stopped after an internal error (${crashed})`;
    }
    this.#error.textContent = message;
    this.#error.hidden = false;
    this.#dispatch("error", { message });
  }

  /** Releases the view; `keepPose` keeps its pose for the next start (a sleeping element). */
  #stop(keepPose = false) {
    this.#generation += 1;
    this.#starting = null;
    live.delete(this);
    if (this.#view) {
      try {
        if (keepPose) this.#pose = this.#view.pose_json();
        this.#view.destroy();
        this.#view.free();
      } catch {
        // Already gone.
      }
      this.#view = null;
      // A WebGL context lives until garbage collection unless lost on purpose; Chromium then
      // counts it among its 16 and evicts the oldest live one ("too many active WebGL
      // contexts"). Only a WebGL2 view's canvas is asked: getContext on another would create one.
      if (this.#backend === "WebGL2") {
        try {
          this.#canvas.getContext("webgl2")?.getExtension("WEBGL_lose_context")?.loseContext();
        } catch {
          // Lost already.
        }
      }
      this.#backend = null;
    }
    this.#handles.replaceChildren();
  }

  /** Releases the GPU context of the element out of view longest when too many are live
   * (past HARD_LIVE, of the least recently used one even in view). */
  #makeRoom() {
    if (live.size < MAX_LIVE) return;
    const idle = (other) => other !== this && other.#view && !other.#starting && !other.#sleeping;
    let victim = [...live].find((other) => idle(other) && !other.#visible);
    if (!victim && live.size >= HARD_LIVE) victim = [...live].find(idle);
    victim?.#sleep();
  }

  /** Puts the view to sleep: its next frame becomes the poster (a canvas is readable only in
   * the task that drew it), then the view and its context are released. It no longer counts
   * as live from now on. */
  #sleep() {
    const view = this.#view;
    const generation = this.#generation;
    this.#sleeping = true;
    this.#wake = false;
    live.delete(this);
    try {
      view.stats(); // any call asks the view for a frame; this callback runs right after it
    } catch {
      // A broken view is released below all the same.
    }
    requestAnimationFrame(() => {
      this.#sleeping = false;
      if (generation !== this.#generation || this.#view !== view) return;
      try {
        this.#poster.src = this.#canvas.toDataURL();
        this.#poster.hidden = false;
      } catch {
        // A canvas that cannot be read: blank until it wakes.
      }
      this.#loaded = false;
      this.#stop(true);
      // Scrolled back while it was falling asleep: wake it again.
      if (this.#wake && this.#visible) this.#start();
      this.#wake = false;
    });
  }

  #start() {
    if (this.#view || this.#starting || !this.isConnected || crashed) return;
    const src = this.getAttribute("src");
    if (!src) return;
    const generation = ++this.#generation;
    this.#error.hidden = true;
    this._startMs = performance.now();
    this.#status.textContent = "Loading…";
    this.#status.hidden = false;
    this.#makeRoom();
    live.add(this);
    const url = new URL(src, document.baseURI).href;
    this.#starting = (async () => {
      const [bindings, bytes] = await Promise.all([loadGlue(), fetchFile(url)]);
      if (generation !== this.#generation) return;
      // A fresh canvas per start: a canvas keeps the first kind of context it gave out.
      const canvas = document.createElement("canvas");
      canvas.setAttribute("part", "canvas");
      this.#canvas.replaceWith(canvas);
      this.#canvas = canvas;
      const interactive = this.hasAttribute("interactive");
      const onChange = (pose) => this.#dispatch("pose-change", { pose: JSON.parse(pose), source: "interaction" });
      const view = await bindings.FaceView.open(
        canvas,
        bytes,
        interactive,
        interactive ? this.#handles : null,
        onChange,
        this.getAttribute("backend") ?? "auto",
      );
      if (generation !== this.#generation) {
        view.destroy();
        view.free();
        return;
      }
      this.#view = view;
      this.#backend = view.backend();
      const orbit = this.getAttribute("camera-orbit");
      if (orbit) view.set_camera_orbit(...parseOrbit(orbit));
      const pose = this.#pose ?? this.getAttribute("pose");
      const expression = this.getAttribute("expression");
      if (pose) view.set_pose_json(pose);
      else if (expression) this.#showExpression(expression);
      this.#pose = null;
      await new Promise((r) => requestAnimationFrame(() => r()));
      this.#loaded = true;
      this.#poster.hidden = true;
      this.#status.hidden = true;
      this.#dispatch("load", { backend: view.backend() });
    })()
      .catch((e) => {
        if (generation !== this.#generation) return;
        live.delete(this);
        this.#status.hidden = true;
        this.#fail(e);
      })
      .finally(() => {
        if (generation === this.#generation) this.#starting = null;
      });
  }

  #showExpression(name) {
    this.#view.set_expression(String(name));
  }
}

if (!customElements.get("fatpad-face")) customElements.define("fatpad-face", FatpadFace);
