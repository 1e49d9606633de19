// The browser figures of issue #4, printed as a table (a benchmark: nothing here is asserted).
// Run through scripts/bench-web, or: node tests/browser/bench/bench.mjs [--runs N] [--moves N]
//
// 1. Navigation → first interactive frame: the fatpad editor (dist/, `window.fatpad.ready`) on
//    WebGPU and on WebGL2 against <model-viewer> (npm @google/model-viewer, its bundled
//    dist/model-viewer.min.js) opening the same public/rig.glb (and public/face.glb), runs
//    alternated A/B/A/B, each in a fresh Chromium with an empty profile (no cache reuse).
// 2. Per pointermove while dragging a handle with every handle offset: fatpad's deform ms and
//    frame ms (`stats()` sampled after every event), and the whole synchronous pointermove
//    handler (timed in the page around a dispatched PointerEvent).
// 3. Gzipped size of the .wasm and .js in dist/ (public/ excluded) the editor loads, against 1.2 MB
//    (the rig worker's wasm, loaded only to rig a head, and the embed / portfolio pages' own files
//    are listed apart).
//
// Prints the table and one PASS/MISS line per target, writes target/bench-web.json. Exits 0
// when a target is missed; non-zero only when something fails to run.
import { execFileSync } from "node:child_process";
import { existsSync, mkdirSync, mkdtempSync, readdirSync, readFileSync, rmSync, statSync, writeFileSync } from "node:fs";
import { tmpdir } from "node:os";
import { dirname, join, relative } from "node:path";
import { fileURLToPath } from "node:url";
import { gzipSync } from "node:zlib";
import { chromium } from "playwright-core";

import { BASE_FLAGS, CHROMIUM, WEBGPU_FLAGS } from "../chromium.mjs";
import { coverage, decodePng } from "../png.mjs";
import { serve } from "../server.mjs";
import { everyHandlePose, median, quantile, summary } from "./common.mjs";

const HERE = dirname(fileURLToPath(import.meta.url));
const ROOT = join(HERE, "..", "..", "..");
const DIST = join(ROOT, "dist");
const MV_DIR = join(ROOT, "node_modules", "@google", "model-viewer");
const TARGET = join(ROOT, "target");
const SHOTS = join(TARGET, "bench-web");

const TARGETS = { firstFrameRatio: 1, deformMs: 1.5, gzipBytes: 1_200_000 };

// ---- arguments ----
const args = process.argv.slice(2);
const opt = { runs: 7, moves: 120, warmup: true };
for (let i = 0; i < args.length; i++) {
  const a = args[i];
  const num = () => {
    const v = Number(args[++i]);
    if (!Number.isInteger(v) || v < 1) throw new Error(`${a} needs a positive integer`);
    return v;
  };
  if (a === "--runs") opt.runs = num();
  else if (a === "--moves") opt.moves = Math.max(num(), 1);
  else if (a === "--no-warmup") opt.warmup = false;
  else if (a === "-h" || a === "--help") {
    console.log("usage: node tests/browser/bench/bench.mjs [--runs N (7)] [--moves N (120)] [--no-warmup]");
    process.exit(0);
  } else throw new Error(`unknown argument ${a}`);
}

// ---- the Chromium flags of the browser tests (WebGPU and WebGL2 on SwiftShader) ----
const FLAGS = [...BASE_FLAGS, ...WEBGPU_FLAGS];
const VIEWPORT = { width: 960, height: 600 };

/** Cross-origin isolation gives both pages 5 µs `performance.now()` instead of 100 µs. */
const ISOLATED = { "cross-origin-opener-policy": "same-origin", "cross-origin-embedder-policy": "require-corp" };

// ---- statistics ----

// ---- browser sessions ----
const messages = {}; // kind → { text → count }
const offline = []; // requests to anything but the local server
let server;
let userAgent = "";

/** A fresh Chromium with an empty profile; `kind` names the page for the message log. */
async function open(kind) {
  const profile = mkdtempSync(join(tmpdir(), "fatpad-bench-"));
  const context = await chromium.launchPersistentContext(profile, {
    executablePath: CHROMIUM,
    headless: true,
    args: FLAGS,
    viewport: VIEWPORT,
    deviceScaleFactor: 1,
  });
  const page = context.pages()[0] ?? (await context.newPage());
  const log = (messages[kind] ??= {});
  const note = (text) => (log[text] = (log[text] ?? 0) + 1);
  page.on("console", (m) => {
    if (m.type() === "error" || m.type() === "warning") note(`${m.type()}: ${m.text()}`);
  });
  page.on("pageerror", (e) => note(`pageerror: ${e.message}`));
  page.on("request", (r) => {
    const url = r.url();
    if (!url.startsWith(server.url) && !/^(data|blob):/.test(url)) offline.push(`${kind}: ${url}`);
  });
  page.on("requestfailed", (r) => note(`request failed: ${r.url()} (${r.failure()?.errorText})`));
  const close = async () => {
    await context.close();
    rmSync(profile, { recursive: true, force: true });
  };
  return { page, close };
}

/** Before any page script: timestamps the resolution of `window.fatpad.ready` in page time. */
function hookReady() {
  const bench = (window.__bench = {});
  let value;
  Object.defineProperty(window, "fatpad", {
    configurable: true,
    enumerable: true,
    get: () => value,
    set: (v) => {
      value = v;
      Promise.resolve(v?.ready).then(
        (backend) => {
          bench.readyMs = performance.now();
          bench.backend = backend;
        },
        (e) => (bench.error = String(e?.message ?? e)),
      );
    },
  });
}

/** One cold load of the fatpad editor: page-time and wall-clock ms to `ready`. */
async function loadFatpad(backend, { shot } = {}) {
  const kind = `fatpad ${backend}`;
  const { page, close } = await open(kind);
  try {
    await page.addInitScript(hookReady);
    const t0 = Date.now();
    await page.goto(`${server.url}?backend=${backend}`, { waitUntil: "commit" });
    await page
      .waitForFunction(() => window.__bench.readyMs !== undefined || window.__bench.error, null, { polling: "raf", timeout: 120_000 })
      .catch((e) => {
        throw new Error(`${kind}: window.fatpad.ready never resolved (web/app.js must assign window.fatpad = {ready, …}): ${e.message}`);
      });
    const wallMs = Date.now() - t0;
    const r = await page.evaluate(() => ({
      ...window.__bench,
      timeOrigin: performance.timeOrigin,
      isolated: window.crossOriginIsolated,
      stats: window.fatpad.stats(),
      ua: navigator.userAgent,
    }));
    if (r.error) throw new Error(`${kind}: ${r.error}`);
    if (r.backend.toLowerCase() !== backend) throw new Error(`${kind}: got backend ${r.backend}`);
    userAgent = r.ua;
    const out = {
      ms: r.readyMs,
      firstFrameMs: r.stats.firstFrameMs,
      wallMs,
      gotoToReadyMs: r.timeOrigin + r.readyMs - t0,
      isolated: r.isolated,
      triangles: r.stats.triangles,
    };
    if (shot) out.coverage = await screenshot(page, shot);
    return out;
  } finally {
    await close();
  }
}

/** Saves a screenshot as SHOTS/`name`.png; returns the share of the central box drawn. */
async function screenshot(page, name) {
  const png = await page.screenshot();
  writeFileSync(join(SHOTS, `${name}.png`), png);
  return coverage(decodePng(png));
}

/** One cold load of model-viewer on public/`model`: page-time and wall-clock ms to its first frame. */
async function loadModelViewer(model, { shot } = {}) {
  const kind = `model-viewer ${model}`;
  const { page, close } = await open(kind);
  try {
    const t0 = Date.now();
    await page.goto(`${server.url}bench/model-viewer.html?model=/public/${model}`, { waitUntil: "commit" });
    await page.waitForFunction(() => window.bench?.done, null, { polling: "raf", timeout: 120_000 });
    const wallMs = Date.now() - t0;
    const r = await page.evaluate(() => ({ ...window.bench, timeOrigin: performance.timeOrigin, isolated: window.crossOriginIsolated }));
    if (r.error) throw new Error(`${kind}: ${r.error}`);
    const out = {
      ms: r.firstFrameMs,
      loadEventMs: r.loadMs,
      visibleMs: r.visibleMs ?? null,
      posterDismissedMs: r.posterDismissedMs ?? null,
      wallMs,
      gotoToReadyMs: r.timeOrigin + r.firstFrameMs - t0,
      isolated: r.isolated,
    };
    if (shot) {
      await page.evaluate(() => new Promise((r) => requestAnimationFrame(() => requestAnimationFrame(r))));
      out.coverage = await screenshot(page, shot);
    }
    return out;
  } finally {
    await close();
  }
}

/** Drags one handle with every handle offset; samples stats() after every pointermove. */
async function dragFigures(backend) {
  const kind = `fatpad ${backend} drag`;
  const { page, close } = await open(kind);
  const frame = () => page.evaluate(() => new Promise((r) => requestAnimationFrame(() => r(window.fatpad.stats()))));
  try {
    await page.goto(`${server.url}?backend=${backend}`);
    const got = await page.evaluate(() => window.fatpad.ready);
    if (got.toLowerCase() !== backend) throw new Error(`${kind}: got backend ${got}`);
    const names = (await page.evaluate(() => window.fatpad.handles())).map((h) => h.name);
    await page.evaluate((p) => window.fatpad.setPose(p), everyHandlePose(names));
    await frame();
    const pose = await page.evaluate(() => window.fatpad.getPose());
    const offset = Object.keys(pose.handles).filter((n) => pose.handles[n].some((c) => c !== 0)).length;
    if (offset !== names.length) throw new Error(`${kind}: only ${offset} of ${names.length} handles offset`);

    // The visible handle nearest the middle of the view.
    const pick = async () => {
      const hs = (await page.evaluate(() => window.fatpad.handles())).filter((h) => h.visible);
      if (!hs.length) throw new Error(`${kind}: no visible handle`);
      const c = { x: VIEWPORT.width / 2, y: VIEWPORT.height / 2 };
      return hs.sort((a, b) => Math.hypot(a.x - c.x, a.y - c.y) - Math.hypot(b.x - c.x, b.y - c.y))[0];
    };
    // Two laps of a 12 px circle around the press point.
    const path = (x0, y0, i, n) => {
      const a = (4 * Math.PI * i) / n;
      return [x0 + 12 * Math.sin(a), y0 - 12 * (1 - Math.cos(a))];
    };

    // (a) Real mouse events through Chromium's input pipeline; stats() after each one's frame.
    const handle = await pick();
    await page.mouse.move(handle.x, handle.y);
    await page.mouse.down();
    const held = (await page.evaluate(() => window.fatpad.handles())).find((h) => h.held);
    if (!held) throw new Error(`${kind}: pressing at ${handle.name} held no handle`);
    let before = await frame();
    const deform = [], frameMs = [];
    let skipped = 0;
    for (let i = 1; i <= opt.moves; i++) {
      const [x, y] = path(handle.x, handle.y, i, opt.moves);
      await page.mouse.move(x, y);
      const s = await frame();
      if (s.deforms === before.deforms + 1 && s.frames > before.frames) {
        deform.push(s.deformMs);
        frameMs.push(s.frameMs);
      } else skipped++;
      before = s;
    }
    await page.mouse.up();
    const after = await frame();

    // (b) The whole synchronous pointermove handler (wasm: drag plane, solve, deform, upload,
    // autosave), timed in the page around dispatchEvent of a PointerEvent like the mouse's.
    const again = await pick();
    await page.evaluate(() => {
      window.__pointerId = null;
      document.getElementById("viewport").addEventListener("pointerdown", (e) => (window.__pointerId = e.pointerId), { once: true });
    });
    await page.mouse.move(again.x, again.y);
    await page.mouse.down();
    const points = Array.from({ length: opt.moves }, (_, i) => path(again.x, again.y, i + 1, opt.moves));
    const handler = await page.evaluate(async (points) => {
      const canvas = document.getElementById("viewport");
      const out = { ms: [], deformMs: [], counted: 0 };
      let deforms = window.fatpad.stats().deforms;
      for (const [x, y] of points) {
        const e = new PointerEvent("pointermove", {
          pointerId: window.__pointerId, pointerType: "mouse", isPrimary: true, buttons: 1,
          clientX: x, clientY: y, bubbles: true, cancelable: true, composed: true,
        });
        const t0 = performance.now();
        canvas.dispatchEvent(e);
        const dt = performance.now() - t0;
        const s = window.fatpad.stats();
        if (s.deforms === deforms + 1) {
          out.ms.push(dt);
          out.deformMs.push(s.deformMs);
          out.counted++;
        }
        deforms = s.deforms;
        await new Promise((r) => requestAnimationFrame(r));
      }
      return out;
    }, points);
    await page.mouse.up();
    const final = await frame();
    if (deform.length < opt.moves / 2) throw new Error(`${kind}: only ${deform.length} of ${opt.moves} moves deformed`);
    return {
      handle: handle.name,
      handles: names.length,
      moves: opt.moves,
      deformMs: summary(deform),
      frameMs: summary(frameMs),
      skipped,
      handlerMs: handler.counted ? summary(handler.ms) : null,
      handlerDeformMs: handler.counted ? summary(handler.deformMs) : null,
      handlerCounted: handler.counted,
      statsAfterDrag: { deformMsMean: after.deformMsMean, frameMsMean: after.frameMsMean, deforms: after.deforms, manipulations: after.manipulations },
      statsFinal: { deformMsMean: final.deformMsMean, frameMsMean: final.frameMsMean, deforms: final.deforms, manipulations: final.manipulations },
    };
  } finally {
    await close();
  }
}

/** Gzip -9 sizes of every .wasm and .js under `dir`, `public/` excluded. */
function shippedSizes(dir) {
  const files = [];
  const walk = (d) => {
    for (const name of readdirSync(d)) {
      const p = join(d, name);
      if (statSync(p).isDirectory()) {
        if (relative(dir, p) !== "public") walk(p);
      } else if (/\.(wasm|js|mjs)$/.test(name)) {
        const body = readFileSync(p);
        files.push({ file: relative(dir, p), raw: body.length, gzip: gzipSync(body, { level: 9 }).length });
      }
    }
  };
  walk(dir);
  for (const f of files) f.loads = loadsWith(f.file);
  const editor = files.filter((f) => f.loads === "editor");
  return { files, raw: editor.reduce((a, f) => a + f.raw, 0), gzip: editor.reduce((a, f) => a + f.gzip, 0) };
}

/** Which page loads a file of dist/: the editor on opening (the budget's), the rig worker's own
 * wasm only when a head is rigged (issue #9: "anything large needed only for rigging loads on
 * demand"), or the embed and portfolio pages. */
function loadsWith(file) {
  if (/^fatpad-rig(_bg\.wasm|\.js)$/.test(file)) return "on demand: rigging a head";
  if (["fatpad-face.js", "embed-frame.js", "portfolio.js"].includes(file)) return "embed / portfolio pages";
  return "editor";
}

// ---- main ----
for (const [what, path] of [["dist/index.html (scripts/build-web)", join(DIST, "index.html")], ["dist/public/rig.glb", join(DIST, "public", "rig.glb")],
  ["dist/public/face.glb", join(DIST, "public", "face.glb")], ["@google/model-viewer (npm ci)", join(MV_DIR, "dist", "model-viewer.min.js")], [`Chromium at ${CHROMIUM}`, CHROMIUM]]) {
  if (!existsSync(path)) throw new Error(`missing ${what}`);
}
mkdirSync(SHOTS, { recursive: true });
const mvVersion = JSON.parse(readFileSync(join(MV_DIR, "package.json"), "utf8")).version;
const chromiumVersion = (() => {
  try {
    return execFileSync(CHROMIUM, ["--version"], { encoding: "utf8", stdio: ["ignore", "pipe", "ignore"] }).trim();
  } catch {
    return "?";
  }
})();
const started = Date.now();
server = await serve({
  "/": DIST,
  "/bench/": HERE,
  "/node_modules/@google/model-viewer/dist/": join(MV_DIR, "dist"),
}, { headers: ISOLATED });

const SLOTS = [
  { key: "fatpad webgpu", label: "fatpad WebGPU, rig.glb", run: (o) => loadFatpad("webgpu", o) },
  { key: "model-viewer rig", label: "model-viewer, rig.glb", run: (o) => loadModelViewer("rig.glb", o) },
  { key: "fatpad webgl2", label: "fatpad WebGL2, rig.glb", run: (o) => loadFatpad("webgl2", o) },
  { key: "model-viewer rig", label: "model-viewer, rig.glb", run: (o) => loadModelViewer("rig.glb", o) },
  { key: "model-viewer face", label: "model-viewer, face.glb", run: (o) => loadModelViewer("face.glb", o) },
];
const loads = {};
let warmup = null;
let drags;
try {
  if (opt.warmup) {
    process.stderr.write("warm-up round (discarded; screenshots in target/bench-web/)…\n");
    warmup = {};
    for (const [i, s] of SLOTS.entries()) {
      if (i === 3) continue;
      warmup[s.key] = await s.run({ shot: s.key.replace(/\s+/g, "-") });
    }
  }
  for (let r = 0; r < opt.runs; r++) {
    process.stderr.write(`load round ${r + 1}/${opt.runs}\n`);
    for (const s of SLOTS) (loads[s.key] ??= []).push(await s.run());
  }
  process.stderr.write("drag figures…\n");
  drags = { webgpu: await dragFigures("webgpu"), webgl2: await dragFigures("webgl2") };
} finally {
  await server.close();
}
const sizes = shippedSizes(DIST);
const mvBundle = readFileSync(join(MV_DIR, "dist", "model-viewer.min.js"));
const mvGzip = gzipSync(mvBundle, { level: 9 }).length;
const seconds = (Date.now() - started) / 1000;

// ---- report ----
const f = (x, d = 1) => (Number.isFinite(x) ? x.toFixed(d) : "-");
const pad = (s, n) => String(s).padEnd(n);
const lpad = (s, n) => String(s).padStart(n);
const first = {};
for (const [key, xs] of Object.entries(loads)) {
  first[key] = {
    ms: summary(xs.map((x) => x.ms)),
    wallMs: summary(xs.map((x) => x.wallMs)),
    gotoToReadyMs: summary(xs.map((x) => x.gotoToReadyMs)),
    samples: xs,
  };
  if (key.startsWith("fatpad")) first[key].firstFrameMs = summary(xs.map((x) => x.firstFrameMs));
  else first[key].loadEventMs = summary(xs.map((x) => x.loadEventMs));
}
const mvRig = first["model-viewer rig"].ms.median;
const ratio = { webgpu: first["fatpad webgpu"].ms.median / mvRig, webgl2: first["fatpad webgl2"].ms.median / mvRig };
const isolated = Object.values(loads).flat().every((x) => x.isolated);

const lines = [];
const p = (s = "") => lines.push(s);
p(`fatpad browser benchmark — ${chromiumVersion}, headless, SwiftShader (CPU rendering), ${VIEWPORT.width}x${VIEWPORT.height} @1x`);
p(`@google/model-viewer ${mvVersion} (dist/model-viewer.min.js); dist/ as built; page clock ${isolated ? "cross-origin isolated (5 µs)" : "NOT isolated (100 µs)"}`);
p();
p(`1. Navigation → first interactive frame, ms (median of ${opt.runs}; each run a fresh Chromium`);
p(`   with an empty profile: no HTTP, shader or storage cache reused; ${opt.warmup ? "one discarded warm-up round;" : "no warm-up;"}`);
p(`   per round: fatpad WebGPU, model-viewer rig, fatpad WebGL2, model-viewer rig, model-viewer face)`);
p(`   ${pad("", 26)}${lpad("in page", 9)}${lpad("min", 8)}${lpad("max", 8)}${lpad("goto→", 9)}${lpad("wall", 8)}`);
const row = (label, x) =>
  p(`   ${pad(label, 26)}${lpad(f(x.ms.median, 0), 9)}${lpad(f(x.ms.min, 0), 8)}${lpad(f(x.ms.max, 0), 8)}${lpad(f(x.gotoToReadyMs.median, 0), 9)}${lpad(f(x.wallMs.median, 0), 8)}`);
row("fatpad WebGPU, rig.glb", first["fatpad webgpu"]);
row("fatpad WebGL2, rig.glb", first["fatpad webgl2"]);
row(`model-viewer, rig.glb (×2)`, first["model-viewer rig"]);
row("model-viewer, face.glb", first["model-viewer face"]);
p(`   in page: performance.now() at ready resolving (fatpad) / at model-viewer's load event + 1 rAF;`);
p(`   goto→: the same instant minus Date.now() before page.goto; wall: until node saw it (polling).`);
p(`   fatpad stats().firstFrameMs median: WebGPU ${f(first["fatpad webgpu"].firstFrameMs.median, 0)}, WebGL2 ${f(first["fatpad webgl2"].firstFrameMs.median, 0)}; ` +
  `model-viewer load event median: rig ${f(first["model-viewer rig"].loadEventMs.median, 0)}, face ${f(first["model-viewer face"].loadEventMs.median, 0)}`);
p(`   ratio fatpad / model-viewer (rig.glb): WebGPU ${f(ratio.webgpu, 2)}, WebGL2 ${f(ratio.webgl2, 2)}`);
if (warmup) {
  p(`   drawn (share of the central box not background, warm-up shots): ` +
    Object.entries(warmup).map(([k, v]) => `${k} ${f(v.coverage * 100, 0)}%`).join(", "));
}
p();
p(`2. Per pointermove, dragging one handle with all ${drags.webgpu.handles} handles offset (${opt.moves} moves, ms)`);
p(`   ${pad("", 34)}${lpad("median", 8)}${lpad("p95", 8)}${lpad("mean", 8)}${lpad("max", 8)}`);
const drow = (label, s) => p(`   ${pad(label, 34)}${lpad(f(s?.median, 3), 8)}${lpad(f(s?.p95, 3), 8)}${lpad(f(s?.mean, 3), 8)}${lpad(f(s?.max, 3), 8)}`);
for (const [b, name] of [["webgpu", "WebGPU"], ["webgl2", "WebGL2"]]) {
  const d = drags[b];
  drow(`${name} deform (stats().deformMs)`, d.deformMs);
  drow(`${name} frame (stats().frameMs)`, d.frameMs);
  drow(`${name} whole pointermove handler`, d.handlerMs);
}
p(`   deform = refresh of the posed mesh + GPU upload; frame = CPU time to encode, submit, present;`);
p(`   handler = dispatchEvent of a PointerEvent (plane, solve, deform, upload, autosave), timed in page.`);
p(`   dragged: ${drags.webgpu.handle} (WebGPU), ${drags.webgl2.handle} (WebGL2); moves without exactly one deform: ` +
  `${drags.webgpu.skipped}, ${drags.webgl2.skipped}`);
p();
p(`3. Shipped code, gzip -9 (dist/, public/ excluded)`);
for (const file of sizes.files) p(`   ${pad(file.file, 40)}${lpad((file.raw / 1000).toFixed(1) + " kB", 12)} raw ${lpad((file.gzip / 1000).toFixed(1) + " kB", 10)} gzip  ${file.loads}`);
p(`   ${pad("total the editor loads", 40)}${lpad((sizes.raw / 1000).toFixed(1) + " kB", 12)} raw ${lpad((sizes.gzip / 1000).toFixed(1) + " kB", 10)} gzip (budget 1200 kB)`);
p(`   for scale: model-viewer.min.js ${(mvBundle.length / 1000).toFixed(1)} kB raw, ${(mvGzip / 1000).toFixed(1)} kB gzip`);
p();
const verdict = (ok) => (ok ? "PASS" : "MISS");
const targets = [
  [ratio.webgpu <= TARGETS.firstFrameRatio, `first frame WebGPU: fatpad ${f(first["fatpad webgpu"].ms.median, 0)} ms vs model-viewer ${f(mvRig, 0)} ms, ratio ${f(ratio.webgpu, 2)} (target ≤ 1)`],
  [ratio.webgl2 <= TARGETS.firstFrameRatio, `first frame WebGL2: fatpad ${f(first["fatpad webgl2"].ms.median, 0)} ms vs model-viewer ${f(mvRig, 0)} ms, ratio ${f(ratio.webgl2, 2)} (target ≤ 1)`],
  [drags.webgpu.deformMs.median < TARGETS.deformMs, `deform WebGPU: median ${f(drags.webgpu.deformMs.median, 3)} ms, p95 ${f(drags.webgpu.deformMs.p95, 3)} ms (target < 1.5 ms)`],
  [drags.webgl2.deformMs.median < TARGETS.deformMs, `deform WebGL2: median ${f(drags.webgl2.deformMs.median, 3)} ms, p95 ${f(drags.webgl2.deformMs.p95, 3)} ms (target < 1.5 ms)`],
  [sizes.gzip <= TARGETS.gzipBytes, `size: ${(sizes.gzip / 1000).toFixed(1)} kB gzip of the wasm + js the editor loads (budget 1200 kB)`],
];
for (const [ok, text] of targets) p(`${verdict(ok)} ${text}`);
const allMessages = Object.entries(messages).flatMap(([kind, m]) => Object.entries(m).map(([text, n]) => `${kind}: ${text}${n > 1 ? ` (×${n})` : ""}`));
p();
p(allMessages.length ? `console errors / warnings:\n${allMessages.map((m) => `   ${m}`).join("\n")}` : "console errors / warnings: none");
p(offline.length ? `requests off localhost: ${[...new Set(offline)].join(", ")}` : "requests off localhost: none");
p(`took ${seconds.toFixed(0)} s`);
console.log(lines.join("\n"));

mkdirSync(TARGET, { recursive: true });
writeFileSync(
  join(TARGET, "bench-web.json"),
  JSON.stringify(
    {
      chromium: chromiumVersion,
      userAgent,
      modelViewer: mvVersion,
      runs: opt.runs,
      moves: opt.moves,
      warmup: opt.warmup,
      freshBrowserPerRun: true,
      crossOriginIsolated: isolated,
      firstFrame: first,
      ratio,
      warmupRound: warmup,
      drag: drags,
      sizes: { ...sizes, budget: TARGETS.gzipBytes, modelViewerMinJs: { raw: mvBundle.length, gzip: mvGzip } },
      targets: targets.map(([ok, text]) => ({ pass: ok, text })),
      messages,
      offLocalhost: [...new Set(offline)],
      seconds,
    },
    null,
    2,
  ) + "\n",
);
