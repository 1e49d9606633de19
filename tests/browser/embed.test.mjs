// End-to-end: <fatpad-face> (web/fatpad-face.js), embed.html and the example portfolio page in
// headless Chromium, and <model-viewer> (npm) playing a saved expression of the editor's
// library .glb. Build first: scripts/build-web. Prints the figures it measures (first frame
// of an embed and of the editor, frame time of the touched embed, shipped sizes).
import { after, before, describe, test } from "node:test";
import assert from "node:assert/strict";
import { mkdirSync, mkdtempSync, readdirSync, readFileSync, rmSync, writeFileSync } from "node:fs";
import { tmpdir } from "node:os";
import { dirname, join } from "node:path";
import { fileURLToPath } from "node:url";
import { gzipSync } from "node:zlib";
import { chromium } from "playwright-core";

import { BASE_FLAGS, CHROMIUM, WEBGPU_FLAGS, consoleProblem } from "./chromium.mjs";
import { decodePng } from "./png.mjs";
import { serve } from "./server.mjs";

const ROOT = join(dirname(fileURLToPath(import.meta.url)), "..", "..");
const DIST = join(ROOT, "dist");
const OUT = join(ROOT, "tests", "out");
const FLAGS = [...BASE_FLAGS, ...WEBGPU_FLAGS];
const CSP =
  "default-src 'self'; script-src 'self' 'wasm-unsafe-eval'; style-src 'self'; img-src 'self' data: blob:; connect-src 'self'; object-src 'none'";

/** A pose of the default template (brows up, mouth corners up). */
const POSE = {
  handles: {
    "brow.L.outer": [0, 0.006, 0.001], "brow.R.outer": [0, 0.006, 0.001],
    "upperLip.L.corner": [0.003, 0.004, 0], "upperLip.R.corner": [-0.003, 0.004, 0],
  },
};

/** Faces on the many-embeds page (Chromium keeps at most 16 WebGL contexts per page). */
const MANY = 20;

let server;
let other; // a second origin, for the postMessage origin checks
let fixtures;
const profiles = [];

/** Test pages: external scripts only (the pages keep the strict CSP a host page would). */
function writePages(dir) {
  const page = (title, body, script) => `<!doctype html><html lang="en"><head><meta charset="utf-8">
<meta http-equiv="Content-Security-Policy" content="${CSP}"><title>${title}</title><link rel="icon" href="data:,">
<link rel="stylesheet" href="/fixtures/pages.css"><script type="module" src="/fatpad-face.js"></script>
${script ? `<script type="module" src="/fixtures/${script}"></script>` : ""}</head><body>${body}</body></html>`;
  writeFileSync(join(dir, "pages.css"), `body { margin: 0; background: #222; }
.grid { display: grid; grid-template-columns: 460px 460px; gap: 10px; padding: 10px; }
.grid fatpad-face { width: 460px; height: 280px; }
.full { display: block; width: 100vw; height: 100vh; border-radius: 0; }
.spacer { height: 2000px; }
.column { display: flex; flex-direction: column; gap: 24px; padding: 10px; }
.column fatpad-face { width: 320px; height: 240px; }
iframe { width: 480px; height: 360px; border: 0; }
model-viewer { width: 600px; height: 600px; background: #111; }\n`);
  // Records what every element tells the page, and CSP violations.
  writeFileSync(join(dir, "record.js"), `window.events = [];
window.violations = [];
document.addEventListener("securitypolicyviolation", (e) => window.violations.push(e.violatedDirective + " " + e.blockedURI));
for (const type of ["load", "error", "pose-change"]) {
  document.addEventListener(type, (e) => {
    if (e.target?.localName === "fatpad-face") window.events.push({ id: e.target.id, type, detail: e.detail });
  }, true);
}
const q = new URLSearchParams(location.search);
if (q.get("pose")) document.getElementById("face").setAttribute("pose", q.get("pose"));
if (q.get("src")) document.getElementById("face").setAttribute("src", q.get("src"));\n`);
  const faces = [
    `<fatpad-face id="a" src="/public/rig.glb" pose='${JSON.stringify(POSE)}'></fatpad-face>`,
    `<fatpad-face id="b" src="/public/rig.glb" camera-orbit="30deg 80deg 110%"></fatpad-face>`,
    `<fatpad-face id="c" src="/public/rig.glb" expression="jawOpen"></fatpad-face>`,
    `<fatpad-face id="d" src="/public/rig.glb" interactive></fatpad-face>`,
  ];
  writeFileSync(join(dir, "four.html"), page("four", `<div class="grid">${faces.join("")}</div>`, "record.js"));
  // More faces than Chromium's 16 WebGL contexts, on WebGL2 (the backend with that limit), in a
  // column taller than the window: every other one posed, the rest at rest.
  const many = Array.from({ length: MANY }, (_, i) =>
    `<fatpad-face id="m${i}" src="/public/rig.glb" backend="webgl2"${i % 2 ? ` pose='${JSON.stringify(POSE)}'` : ""}></fatpad-face>`);
  writeFileSync(join(dir, "many.html"), page("many", `<div class="column">${many.join("")}</div>`, "record.js"));
  writeFileSync(join(dir, "lazy.html"), page("lazy",
    `<fatpad-face id="top" src="/public/rig.glb"></fatpad-face><div class="spacer"></div><fatpad-face id="below" src="/public/rig.glb"></fatpad-face>`, "record.js"));
  writeFileSync(join(dir, "same.html"), page("same", `<fatpad-face id="face" class="full" loading="eager"></fatpad-face>`, "record.js"));
  writeFileSync(join(dir, "broken.html"), page("broken",
    `<p id="host">host page text</p><fatpad-face id="missing" src="/public/no-such.glb"></fatpad-face>
<fatpad-face id="notrig" src="/public/face.glb"></fatpad-face><fatpad-face id="badpose" src="/public/rig.glb" pose="{oops"></fatpad-face>
<fatpad-face id="ok" src="/public/rig.glb"></fatpad-face>`, "record.js"));
  // A parent page for embed.html: ask(type, payload) posts to the frame and waits for the reply.
  writeFileSync(join(dir, "parent.js"), `const frame = document.getElementById("frame");
const q = new URLSearchParams(location.search);
frame.src = q.get("embed");
window.received = [];
let next = 1;
const waiting = new Map();
window.addEventListener("message", (e) => {
  if (e.source !== frame.contentWindow) return;
  window.received.push({ origin: e.origin, data: e.data });
  const w = waiting.get(e.data?.id);
  if (w) { waiting.delete(e.data.id); w(e.data); }
});
window.ask = (type, extra = {}, timeoutMs = 1500) => new Promise((resolve) => {
  const id = next++;
  waiting.set(id, resolve);
  frame.contentWindow.postMessage({ type, id, ...extra }, "*");
  setTimeout(() => { if (waiting.delete(id)) resolve(null); }, timeoutMs);
});\n`);
  writeFileSync(join(dir, "parent.html"), `<!doctype html><html lang="en"><head><meta charset="utf-8"><title>parent</title>
<link rel="icon" href="data:,"><link rel="stylesheet" href="/fixtures/pages.css"><script type="module" src="/fixtures/parent.js"></script></head>
<body><iframe id="frame" title="face"></iframe></body></html>`);
  // <model-viewer> playing one animation of a library .glb.
  writeFileSync(join(dir, "mv.js"), `const q = new URLSearchParams(location.search);
const viewer = document.getElementById("mv");
window.mv = { loaded: false, error: null, animations: [] };
viewer.addEventListener("load", () => { window.mv.loaded = true; window.mv.animations = viewer.availableAnimations; });
viewer.addEventListener("error", (e) => { window.mv.error = String(e.detail?.sourceError ?? e.type); });
if (q.get("animation")) viewer.setAttribute("animation-name", q.get("animation"));
viewer.setAttribute("src", q.get("src"));\n`);
  writeFileSync(join(dir, "mv.html"), `<!doctype html><html lang="en"><head><meta charset="utf-8"><title>mv</title>
<link rel="icon" href="data:,"><link rel="stylesheet" href="/fixtures/pages.css">
<script type="module" src="/node_modules/@google/model-viewer/dist/model-viewer.min.js"></script>
</head><body><model-viewer id="mv" camera-orbit="0deg 90deg 0.55m" field-of-view="30deg" interaction-prompt="none" exposure="1"></model-viewer>
<script type="module" src="/fixtures/mv.js"></script></body></html>`);
}

before(async () => {
  mkdirSync(OUT, { recursive: true });
  fixtures = mkdtempSync(join(tmpdir(), "fatpad-embed-"));
  writePages(fixtures);
  const mounts = {
    "/": DIST, "/fixtures/": fixtures,
    "/node_modules/@google/model-viewer/dist/": join(ROOT, "node_modules", "@google", "model-viewer", "dist"),
  };
  server = await serve(mounts);
  other = await serve(mounts);
});

after(async () => {
  await server?.close();
  await other?.close();
  for (const dir of [fixtures, ...profiles]) if (dir) rmSync(dir, { recursive: true, force: true });
});

async function open(viewport = { width: 960, height: 600 }) {
  const profile = mkdtempSync(join(tmpdir(), "fatpad-embed-chromium-"));
  profiles.push(profile);
  const context = await chromium.launchPersistentContext(profile, {
    executablePath: CHROMIUM, headless: true, args: FLAGS, viewport, hasTouch: true,
  });
  const page = context.pages()[0] ?? (await context.newPage());
  const messages = [];
  page.on("console", (m) => {
    if (consoleProblem(m)) messages.push(`${m.type()}: ${m.text()}${/^Failed to load resource/.test(m.text()) ? ` (${m.location()?.url})` : ""}`);
  });
  page.on("pageerror", (e) => messages.push(`pageerror: ${e.message}`));
  return { context, page, messages, cdp: await context.newCDPSession(page) };
}

const frame = (page) => page.evaluate(() => new Promise((r) => requestAnimationFrame(() => requestAnimationFrame(r))));

/** Waits until every element named has fired `load` (or one fired `error`). */
function loaded(page, ids, timeout = 90_000) {
  return page.waitForFunction(
    (ids) => ids.every((id) => window.events.some((e) => e.id === id && (e.type === "load" || e.type === "error"))),
    ids,
    { timeout, polling: 100 },
  );
}

/** The share of `clip` (default: all) in skin tones: red above 120 and above blue (not the dark
 * background, not white). */
function skin(png, clip = { x: 0, y: 0, width: png.width, height: png.height }) {
  let n = 0;
  for (let y = clip.y; y < clip.y + clip.height; y++) {
    for (let x = clip.x; x < clip.x + clip.width; x++) {
      const i = 4 * (y * png.width + x);
      const [r, g, b] = [png.data[i], png.data[i + 1], png.data[i + 2]];
      if (r > 120 && r > b + 20 && g > 60) n++;
    }
  }
  return n / (clip.width * clip.height);
}

const errorsOf = (page) => page.evaluate(() => window.events.filter((e) => e.type === "error"));
const median = (xs) => [...xs].sort((a, b) => a - b)[Math.floor(xs.length / 2)];

/** Pixels of two decoded screenshots that differ by more than `tol` in some channel, in `clip`. */
function diff(a, b, clip, tol = 24) {
  let n = 0;
  for (let y = clip.y; y < clip.y + clip.height; y++) {
    for (let x = clip.x; x < clip.x + clip.width; x++) {
      const i = 4 * (y * a.width + x);
      if (Math.abs(a.data[i] - b.data[i]) > tol || Math.abs(a.data[i + 1] - b.data[i + 1]) > tol || Math.abs(a.data[i + 2] - b.data[i + 2]) > tol) n++;
    }
  }
  return n;
}

describe("<fatpad-face>", () => {
  test("shows the same pose as the editor, pixel for pixel within a small diff (first frames printed)", async () => {
    // Each page in a fresh browser profile: nothing compiled or cached by the other.
    const first = await open();
    const { context, page, messages } = first;
    let second = null;
    try {
      // The editor, at the pose, markers hidden (the embed has none when read-only).
      await page.goto(`${server.url}?backend=webgpu`);
      await page.evaluate(() => window.fatpad.ready);
      const editorFirst = await page.evaluate(() => window.fatpad.stats().firstFrameMs);
      await page.evaluate((p) => window.fatpad.setPose(p), POSE);
      const editorPositions = await page.evaluate(() => Array.from(window.fatpad.positions()));
      await page.evaluate(() => { document.getElementById("handles").style.display = "none"; });
      await frame(page);
      const editorPng = await page.screenshot();
      writeFileSync(join(OUT, "embed-same-editor.png"), editorPng);

      second = await open();
      const embedPage = second.page;
      await embedPage.goto(`${server.url}fixtures/same.html?src=/public/rig.glb&pose=${encodeURIComponent(JSON.stringify(POSE))}`);
      await loaded(embedPage, ["face"]);
      assert.deepEqual(await errorsOf(embedPage), []);
      const stats = await embedPage.evaluate(() => document.getElementById("face").stats());
      const embedPositions = await embedPage.evaluate(() => Array.from(document.getElementById("face").positions()));
      assert.deepEqual(embedPositions, editorPositions, "the same posed vertices, bit for bit");
      await frame(embedPage);
      const embedPng = await embedPage.screenshot();
      writeFileSync(join(OUT, "embed-same-embed.png"), embedPng);
      // The middle of the window (the toolbar and status lines of the editor are outside it).
      const clip = { x: 280, y: 90, width: 400, height: 420 };
      const [a, b] = [decodePng(editorPng), decodePng(embedPng)];
      const differing = diff(a, b, clip);
      console.log(`# <fatpad-face> vs editor, same pose: ${differing} of ${clip.width * clip.height} pixels differ by > 24/255`);
      assert.ok(differing < clip.width * clip.height * 0.002, `${differing} pixels differ`);
      // The compared region is the face, not the background (the comparison can fail).
      let lit = 0;
      for (let y = clip.y; y < clip.y + clip.height; y++) {
        for (let x = clip.x; x < clip.x + clip.width; x++) if (b.data[4 * (y * b.width + x)] > 120) lit++;
      }
      assert.ok(lit > clip.width * clip.height * 0.4, `${lit} skin pixels in the compared region`);
      console.log(`# first frame (ms since navigation): editor ${editorFirst.toFixed(0)}, <fatpad-face> ${stats.firstFrameMs.toFixed(0)} (${stats.backend})`);
      // A figure, not an assertion (tests never time things; the machine may be busy).
      assert.deepEqual(await embedPage.evaluate(() => window.violations), []);
      assert.deepEqual(messages, []);
      assert.deepEqual(second.messages, []);
    } finally {
      await context.close();
      await second?.context.close();
    }
  });

  test("four on one page: each loads, the touched one poses with pose-change events; read-only ones ignore touches", async () => {
    const { context, page, messages, cdp } = await open({ width: 960, height: 620 });
    try {
      await page.goto(`${server.url}fixtures/four.html`);
      await loaded(page, ["a", "b", "c", "d"]);
      assert.deepEqual(await errorsOf(page), []);
      const contexts = await page.evaluate(() => [...document.querySelectorAll("fatpad-face")].map((f) => f.stats()?.backend));
      assert.deepEqual(contexts.length, 4);
      assert.ok(contexts.every((b) => b === "WebGPU" || b === "WebGL2"), String(contexts));
      await frame(page);
      writeFileSync(join(OUT, "embed-four.png"), await page.screenshot());
      // Each shows its own face: `a` posed, `c` the jawOpen unit, `b`/`d` at rest.
      const pos = await page.evaluate(() => Object.fromEntries(["a", "b", "c", "d"].map((id) => [id, Array.from(document.getElementById(id).positions())])));
      assert.notDeepEqual(pos.a, pos.b);
      assert.notDeepEqual(pos.c, pos.b);
      assert.deepEqual(pos.d, pos.b);

      // Touch-drag the interactive one's handle: it poses, pose-change once per gesture.
      const h = await page.evaluate(() => document.getElementById("d").handles().find((x) => x.name === "brow.L.outer"));
      const start = { x: h.x, y: h.y };
      await cdp.send("Input.dispatchTouchEvent", { type: "touchStart", touchPoints: [{ ...start, id: 0 }] });
      const wall = [];
      for (let i = 1; i <= 12; i++) {
        const t0 = performance.now();
        await cdp.send("Input.dispatchTouchEvent", { type: "touchMove", touchPoints: [{ x: start.x, y: start.y - 2 * i, id: 0 }] });
        await page.evaluate(() => new Promise((r) => requestAnimationFrame(r)));
        wall.push(performance.now() - t0);
      }
      await cdp.send("Input.dispatchTouchEvent", { type: "touchEnd", touchPoints: [] });
      await frame(page);
      const dStats = await page.evaluate(() => document.getElementById("d").stats());
      console.log(`# touched embed (4 on the page): frame ${dStats.frameMsMean.toFixed(2)} ms CPU mean, ${median(wall).toFixed(1)} ms median wall per move (touch → next animation frame)`);
      const pose = await page.evaluate(() => document.getElementById("d").getPose());
      assert.ok(pose.handles["brow.L.outer"][1] > 0.002, JSON.stringify(pose));
      const changes = await page.evaluate(() => window.events.filter((e) => e.type === "pose-change" && e.id === "d"));
      assert.equal(changes.length, 1);
      assert.equal(changes[0].detail.source, "interaction");
      assert.deepEqual(changes[0].detail.pose, pose);

      // A touch on a read-only face changes nothing there.
      const hb = await page.evaluate(() => document.getElementById("b").handles().find((x) => x.name === "brow.L.outer"));
      const before = await page.evaluate(() => Array.from(document.getElementById("b").positions()));
      await cdp.send("Input.dispatchTouchEvent", { type: "touchStart", touchPoints: [{ x: hb.x, y: hb.y, id: 0 }] });
      await cdp.send("Input.dispatchTouchEvent", { type: "touchMove", touchPoints: [{ x: hb.x, y: hb.y - 30, id: 0 }] });
      await cdp.send("Input.dispatchTouchEvent", { type: "touchEnd", touchPoints: [] });
      assert.deepEqual(await page.evaluate(() => Array.from(document.getElementById("b").positions())), before);

      // setPose / getPose round trip; a bad pose is refused inside the element.
      const ok = await page.evaluate((p) => document.getElementById("b").setPose(p), POSE);
      assert.equal(ok, true);
      assert.deepEqual(await page.evaluate(() => document.getElementById("b").getPose()), POSE);
      const refused = await page.evaluate(() => document.getElementById("b").setPose({ handles: { "no.such": [0, 0, 0] } }));
      assert.equal(refused, false);
      assert.deepEqual(await page.evaluate(() => document.getElementById("b").getPose()), POSE);
      const shown = await page.evaluate(() => document.getElementById("b").shadowRoot.querySelector(".error").textContent);
      assert.match(shown, /no\.such/);
      assert.deepEqual(await page.evaluate(() => window.violations), []);
      assert.deepEqual(messages, []);
    } finally {
      await context.close();
    }
  });

  test("lazy: an element below the fold starts only when scrolled into view", async () => {
    const { context, page, messages } = await open();
    try {
      await page.goto(`${server.url}fixtures/lazy.html`);
      await loaded(page, ["top"]);
      await page.waitForTimeout(500);
      assert.equal(await page.evaluate(() => document.getElementById("below").stats()), null, "not started off screen");
      await page.evaluate(() => document.getElementById("below").scrollIntoView());
      await loaded(page, ["below"]);
      assert.ok(await page.evaluate(() => document.getElementById("below").loaded));
      assert.deepEqual(messages, []);
    } finally {
      await context.close();
    }
  });

  test("twenty on one page (WebGL2, 16 contexts at most): start when scrolled to, release when scrolled away, all show their face", async () => {
    const { context, page, messages } = await open({ width: 900, height: 600 });
    try {
      await page.goto(`${server.url}fixtures/many.html`);
      const ids = Array.from({ length: MANY }, (_, i) => `m${i}`);
      const state = () => page.evaluate((ids) => ids.map((id) => {
        const f = document.getElementById(id);
        const poster = f.shadowRoot.querySelector(".poster");
        return { id, live: f.stats() !== null, loaded: f.loaded, poster: poster.hidden ? null : poster.src };
      }), ids);
      await loaded(page, ["m0"]);
      await page.waitForTimeout(300);
      const atTop = await state();
      assert.ok(atTop.filter((s) => s.live).length <= 4, `only the faces near the view start (${atTop.filter((s) => s.live).map((s) => s.id)})`);
      assert.equal(atTop[MANY - 1].live, false);

      // Scroll down one face at a time; each face loads when it comes into view, and no more
      // than HARD_LIVE contexts are held at any time.
      let mostLive = 0;
      for (let i = 0; i < MANY; i++) {
        await page.evaluate((id) => document.getElementById(id).scrollIntoView({ block: "center" }), ids[i]);
        await page.waitForFunction((id) => document.getElementById(id).loaded, ids[i], { timeout: 90_000, polling: 100 });
        mostLive = Math.max(mostLive, (await state()).filter((s) => s.live).length);
      }
      await frame(page);
      const atBottom = await state();
      console.log(`# ${MANY} embeds on WebGL2, scrolled through: at most ${mostLive} live views at once, ${atBottom.filter((s) => s.live).length} live at the bottom`);
      assert.ok(mostLive <= 12, `${mostLive} live views`);
      // The ones scrolled away were released and show their last frame as the poster: a face.
      const asleep = atBottom.filter((s) => !s.live);
      assert.ok(asleep.length >= MANY - 8, `${asleep.length} released`);
      for (const s of asleep) {
        assert.ok(s.poster?.startsWith("data:image/png"), `${s.id} keeps its last frame as a poster`);
        assert.ok(skin(decodePng(Buffer.from(s.poster.split(",")[1], "base64"))) > 0.15, `${s.id}'s poster shows the face`);
      }

      // Back to the top: the first faces wake, with their pose, and are drawn.
      await page.evaluate(() => window.scrollTo(0, 0));
      await page.waitForFunction(() => document.getElementById("m0").loaded && document.getElementById("m1").loaded, null, { timeout: 90_000, polling: 100 });
      await frame(page);
      assert.deepEqual(await page.evaluate(() => document.getElementById("m1").getPose()), POSE);
      assert.deepEqual(await page.evaluate(() => document.getElementById("m0").getPose()), { handles: {} });
      const loads = await page.evaluate(() => window.events.filter((e) => e.id === "m0" && e.type === "load").length);
      assert.equal(loads, 2, "m0 was released and started again");
      const png = await page.screenshot();
      writeFileSync(join(OUT, "embed-many-top.png"), png);
      const shot = decodePng(png);
      const box = await page.evaluate(() => {
        const r = document.getElementById("m1").getBoundingClientRect();
        return { x: Math.round(r.x), y: Math.round(r.y), width: Math.round(r.width), height: Math.round(r.height) };
      });
      assert.ok(skin(shot, box) > 0.15, "m1 shows its face again");
      assert.deepEqual(await errorsOf(page), []);
      // Chromium warns "Too many active WebGL contexts. Oldest context will be lost." when a page
      // holds more than 16: any warning fails here.
      assert.deepEqual(messages, []);
    } finally {
      await context.close();
    }
  });

  test("errors stay inside the element; the host page and the other faces go on", async () => {
    const { context, page, messages } = await open({ width: 1300, height: 700 });
    try {
      await page.goto(`${server.url}fixtures/broken.html`);
      await loaded(page, ["missing", "notrig", "badpose", "ok"]);
      const errors = await errorsOf(page);
      const byId = Object.fromEntries(errors.map((e) => [e.id, e.detail.message]));
      assert.match(byId.missing, /HTTP 404/);
      assert.match(byId.notrig, /not a fatpad face/);
      assert.match(byId.badpose, /pose/);
      assert.equal(byId.ok, undefined);
      for (const id of ["missing", "notrig"]) {
        const text = await page.evaluate((id) => document.getElementById(id).shadowRoot.querySelector(".error").textContent, id);
        assert.equal(text, byId[id]);
      }
      assert.equal(await page.textContent("#host"), "host page text");
      writeFileSync(join(OUT, "embed-errors.png"), await page.screenshot());
      // The 404 of the missing face itself is the only console message (the browser logs
      // failed fetches); any other failed load (a script, the wasm, a texture) fails the test.
      const missing404 = /^error: Failed to load resource: the server responded with a status of 404 \(Not Found\) \(http:\/\/127\.0\.0\.1:\d+\/public\/no-such\.glb\)$/;
      assert.deepEqual(messages.filter((m) => !missing404.test(m)), []);
      assert.ok(!messages.some((m) => m.startsWith("pageerror")));
    } finally {
      await context.close();
    }
  });

  test("shipped wasm + js of the embed is not more than the editor's", () => {
    const gz = (name) => gzipSync(readFileSync(join(DIST, name))).length;
    const files = readdirSync(DIST);
    const glue = files.find((f) => /^fatpad-web-.*\.js$/.test(f));
    // The page's wasm (the rig worker's fatpad-rig_bg.wasm loads only when a head is rigged).
    const wasm = files.find((f) => /^fatpad-web-.*_bg\.wasm$/.test(f));
    const manifest = JSON.parse(readFileSync(join(DIST, "fatpad-wasm.json"), "utf8"));
    assert.deepEqual(manifest, { js: glue, wasm }, "fatpad-wasm.json names this build's files");
    const embed = gz("fatpad-face.js") + gz(glue) + gz(wasm);
    const editor = ["app.js", "library.js", "rigging.js", "compute.js", "worker.js"].reduce((s, f) => s + gz(f), 0) + gz(glue) + gz(wasm);
    console.log(`# shipped gzip: embed ${(embed / 1024).toFixed(0)} KB (fatpad-face.js ${(gz("fatpad-face.js") / 1024).toFixed(1)} KB + glue + wasm), editor ${(editor / 1024).toFixed(0)} KB`);
    assert.ok(embed <= editor);
  });
});

describe("embed.html", () => {
  test("postMessage: get and set the pose, events, only with an allowed origin", async () => {
    const { context, page, messages } = await open();
    try {
      const pose = encodeURIComponent(JSON.stringify(POSE));
      // Same origin (the default allowed origin).
      const embed = encodeURIComponent(`${server.url}embed.html?src=public/rig.glb&pose=${pose}&interactive=1`);
      await page.goto(`${server.url}fixtures/parent.html?embed=${embed}`);
      await page.waitForFunction(() => window.received.some((m) => m.data?.type === "fatpad:load"), null, { timeout: 90_000 });
      const got = await page.evaluate(() => window.ask("fatpad:get-pose"));
      assert.deepEqual(got.pose, POSE);
      const set = await page.evaluate(() => window.ask("fatpad:set-pose", { pose: { handles: { "brow.L.outer": [0, 0.004, 0] } } }));
      assert.equal(set.type, "fatpad:ok");
      assert.deepEqual((await page.evaluate(() => window.ask("fatpad:get-pose"))).pose, { handles: { "brow.L.outer": [0, 0.004, 0] } });
      const bad = await page.evaluate(() => window.ask("fatpad:set-pose", { pose: { handles: { "nope": [0, 0, 0] } } }));
      assert.equal(bad.type, "fatpad:error");
      assert.match(bad.message, /nope/);
      assert.ok((await page.evaluate(() => window.received)).some((m) => m.data?.type === "fatpad:pose-change"));
      writeFileSync(join(OUT, "embed-iframe.png"), await page.screenshot());

      // A parent on another origin: ignored unless the embed allows it with ?origin=.
      const otherOrigin = new URL(other.url).origin;
      await page.goto(`${other.url}fixtures/parent.html?embed=${embed}`);
      await page.waitForTimeout(3000);
      assert.equal(await page.evaluate(() => window.ask("fatpad:get-pose", {}, 2000)), null, "no reply to another origin");
      assert.ok(!(await page.evaluate(() => window.received)).some((m) => m.data?.pose), "no pose sent to another origin");
      const allowed = encodeURIComponent(`${server.url}embed.html?src=public/rig.glb&pose=${pose}&origin=${otherOrigin}`);
      await page.goto(`${other.url}fixtures/parent.html?embed=${allowed}`);
      await page.waitForFunction(() => window.received.some((m) => m.data?.type === "fatpad:load"), null, { timeout: 90_000 });
      assert.deepEqual((await page.evaluate(() => window.ask("fatpad:get-pose"))).pose, POSE);
      assert.deepEqual(messages, []);
    } finally {
      await context.close();
    }
  });
});

describe("portfolio page", () => {
  test("three expressions from the library .glb, one interactive; no CSP violation, no error", async () => {
    const { context, page, messages } = await open({ width: 1040, height: 560 });
    try {
      await page.goto(`${server.url}portfolio.html`);
      await page.waitForFunction(() => [...document.querySelectorAll("fatpad-face")].every((f) => f.loaded), null, { timeout: 90_000 });
      const poses = await page.evaluate(() => [...document.querySelectorAll("fatpad-face")].map((f) => f.getPose()));
      assert.equal(poses.length, 3);
      for (const p of poses) assert.ok(Object.keys(p.handles).length > 0, "each shows a saved pose");
      assert.notDeepEqual(poses[0], poses[1]);
      assert.notDeepEqual(poses[1], poses[2]);
      assert.deepEqual(await page.evaluate(() => document.getElementById("play").expressions()), ["smile", "surprise", "sadness"]);
      await frame(page);
      const shot = await page.screenshot();
      writeFileSync(join(OUT, "portfolio.png"), shot);
      const png = decodePng(shot);
      for (const id of ["smile", "surprise", "play"]) {
        const box = await page.evaluate((id) => {
          const r = document.getElementById(id).getBoundingClientRect();
          return { x: Math.round(r.x + r.width * 0.3), y: Math.round(r.y + r.height * 0.3), width: Math.round(r.width * 0.4), height: Math.round(r.height * 0.3) };
        }, id);
        assert.ok(skin(png, box) > 0.5, `${id}: a skin-coloured face in the middle of the element`);
      }
      assert.deepEqual(messages, []);
    } finally {
      await context.close();
    }
  });
});

describe("<model-viewer> plays a saved expression", () => {
  test("animation-name of the library .glb moves the face where the pose moved it", async () => {
    const { context, page, messages } = await open({ width: 600, height: 600 });
    try {
      const shotOf = async (animation) => {
        await page.goto(`${server.url}fixtures/mv.html?src=/public/portfolio.glb${animation ? `&animation=${animation}` : ""}`);
        await page.waitForFunction(() => window.mv.loaded || window.mv.error, null, { timeout: 90_000 });
        assert.equal(await page.evaluate(() => window.mv.error), null);
        if (animation) {
          await page.evaluate(() => document.getElementById("mv").play({ repetitions: 1 }));
          // Weights 0 → 1 → hold: wait past the ramp.
          await page.waitForTimeout(2500);
        }
        await frame(page);
        return page.screenshot();
      };
      const rest = await shotOf(null);
      assert.deepEqual(await page.evaluate(() => window.mv.animations), ["smile", "surprise", "sadness"]);
      const surprise = await shotOf("surprise");
      writeFileSync(join(OUT, "model-viewer-rest.png"), rest);
      writeFileSync(join(OUT, "model-viewer-surprise.png"), surprise);
      const [a, b] = [decodePng(rest), decodePng(surprise)];
      // The file's `skin` material reaches <model-viewer>: the face is skin-coloured, not the
      // white of a file without a material (the forehead and cheeks, away from the eyes).
      const tone = skin(a, { x: 220, y: 120, width: 160, height: 120 });
      const centre = a.data.slice(4 * (180 * a.width + 300), 4 * (180 * a.width + 300) + 3);
      console.log(`# <model-viewer> rest: ${(100 * tone).toFixed(0)} % of the forehead in skin tones (rgb ${[...centre]} at its middle)`);
      assert.ok(tone > 0.8, `the face is skin-coloured, not white (${(100 * tone).toFixed(0)} %, rgb ${[...centre]})`);
      // The surprise pose (fitted to browInnerUp, browOuterUp, eyeWide and jawOpen 0.3) opens the
      // mouth and widens the eyes; the top of the skull (forehead pads only) moves far less.
      const mouth = diff(a, b, { x: 220, y: 430, width: 160, height: 80 });
      const eyes = diff(a, b, { x: 180, y: 270, width: 240, height: 60 });
      const skull = diff(a, b, { x: 200, y: 60, width: 200, height: 80 });
      console.log(`# <model-viewer animation-name="surprise">: ${mouth} pixels changed at the mouth, ${eyes} at the eyes, ${skull} on the skull`);
      assert.ok(mouth > 300, `${mouth}`);
      assert.ok(eyes > 50, `${eyes}`);
      assert.ok(skull < mouth / 10, `${skull}`);
      assert.deepEqual(messages.filter((m) => !/WebGL|GPU stall/.test(m)), []);
    } finally {
      await context.close();
    }
  });
});
