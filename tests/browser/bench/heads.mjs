// The page figures of issue #9 for heads rigged by `fatpad rig` (a benchmark: nothing here is
// asserted). Run through scripts/bench-heads, or:
//
//   node tests/browser/bench/heads.mjs DIR [--runs N (5)] [--moves N (60)] [--backend webgpu|webgl2]
//                                           [--baseline DIST]
//
// DIR holds rig files (`rig-*.glb`, e.g. the 3k / 20k / 50k heads scripts/bench-heads makes).
// For the default rig (public/rig.glb) and each of them, in a fresh Chromium with an empty
// profile each time, runs alternated (default, head A, head B, …, default, …):
// 1. open: navigation → `window.fatpad.ready` (the editor with its default face), then
//    `window.fatpad.loadModel(url)` → resolved (fetched, read, uploaded and drawn: the first
//    interactive frame of that model). "open to interactive" for a head is the navigation
//    time plus its loadModel time, against the default face's navigation time plus its own
//    loadModel time in the same runs.
// 2. drag: every handle offset a few mm, then one handle dragged with the mouse for N moves;
//    fatpad's deform ms per pointermove (`stats().deformMs`, the wasm deform of every pad).
// With --baseline DIST (another build's dist/, e.g. main's copied aside), every run of a model is
// made on both builds, alternated, and each row is printed for both: a comparison in one run.
// Prints a table (medians over the runs) and writes target/bench-heads.json.
import { mkdtempSync, readdirSync, rmSync, statSync, writeFileSync } from "node:fs";
import { tmpdir } from "node:os";
import { basename, dirname, join, resolve } from "node:path";
import { fileURLToPath } from "node:url";
import { chromium } from "playwright-core";

import { BASE_FLAGS, CHROMIUM, WEBGL_FLAGS, WEBGPU_FLAGS } from "../chromium.mjs";
import { serve } from "../server.mjs";
import { everyHandlePose, median, quantile } from "./common.mjs";

const HERE = dirname(fileURLToPath(import.meta.url));
const ROOT = join(HERE, "..", "..", "..");
const DIST = join(ROOT, "dist");

const args = process.argv.slice(2);
const opt = { runs: 5, moves: 60, backend: "webgpu", dir: null, baseline: null };
for (let i = 0; i < args.length; i++) {
  const a = args[i];
  if (a === "--runs") opt.runs = Math.max(1, Number(args[++i]) | 0);
  else if (a === "--moves") opt.moves = Math.max(1, Number(args[++i]) | 0);
  else if (a === "--backend") opt.backend = args[++i];
  else if (a === "--baseline") opt.baseline = resolve(args[++i]);
  else if (a === "-h" || a === "--help") {
    console.log("usage: node tests/browser/bench/heads.mjs DIR [--runs N] [--moves N] [--backend webgpu|webgl2] [--baseline DIST]");
    process.exit(0);
  } else if (!opt.dir) opt.dir = resolve(a);
  else throw new Error(`unknown argument ${a}`);
}
if (!opt.dir) throw new Error("usage: heads.mjs DIR (rig-*.glb files)");
if (!["webgpu", "webgl2"].includes(opt.backend)) throw new Error(`--backend: webgpu or webgl2, not ${opt.backend}`);

const FLAGS = [...BASE_FLAGS, ...(opt.backend === "webgpu" ? WEBGPU_FLAGS : WEBGL_FLAGS)];
const VIEWPORT = { width: 960, height: 600 };

const heads = readdirSync(opt.dir).filter((n) => /^rig-.*\.glb$/.test(n)).sort((a, b) => statSync(join(opt.dir, a)).size - statSync(join(opt.dir, b)).size);
if (!heads.length) throw new Error(`${opt.dir}: no rig-*.glb`);
const models = [{ name: "default face (public/rig.glb)", url: "public/rig.glb", bytes: statSync(join(ROOT, "public", "rig.glb")).size }]
  .concat(heads.map((n) => ({ name: basename(n, ".glb"), url: `heads/${n}`, bytes: statSync(join(opt.dir, n)).size })));

const builds = [{ label: "this build", dist: DIST }].concat(opt.baseline ? [{ label: "baseline", dist: opt.baseline }] : []);
for (const b of builds) b.server = await serve({ "/": b.dist, "/public/": join(ROOT, "public"), "/heads/": opt.dir });
const problems = [];

async function once(model, server) {
  const profile = mkdtempSync(join(tmpdir(), "fatpad-bench-heads-"));
  const context = await chromium.launchPersistentContext(profile, { executablePath: CHROMIUM, headless: true, args: FLAGS, viewport: VIEWPORT, deviceScaleFactor: 1 });
  const page = context.pages()[0] ?? (await context.newPage());
  page.on("pageerror", (e) => problems.push(`${model.name}: ${e.message}`));
  page.on("console", (m) => m.type() === "error" && problems.push(`${model.name}: ${m.text()}`));
  const frame = () => page.evaluate(() => new Promise((r) => requestAnimationFrame(() => requestAnimationFrame(() => r(window.fatpad.stats())))));
  try {
    const t0 = Date.now();
    await page.goto(`${server.url}?backend=${opt.backend}`);
    await page.evaluate(() => window.fatpad.ready);
    const navigationMs = Date.now() - t0;
    const loadMs = await page.evaluate(async (url) => {
      const t = performance.now();
      await window.fatpad.loadModel(url);
      return performance.now() - t;
    }, model.url);
    const stats = await frame();
    const names = (await page.evaluate(() => window.fatpad.handles())).map((h) => h.name);
    await page.evaluate((p) => window.fatpad.setPose(p), everyHandlePose(names));
    await frame();
    const hs = (await page.evaluate(() => window.fatpad.handles())).filter((h) => h.visible);
    const c = { x: VIEWPORT.width / 2, y: VIEWPORT.height / 2 };
    const h = hs.sort((a, b) => Math.hypot(a.x - c.x, a.y - c.y) - Math.hypot(b.x - c.x, b.y - c.y))[0];
    await page.mouse.move(h.x, h.y);
    await page.mouse.down();
    let before = await frame();
    const deform = [];
    for (let i = 1; i <= opt.moves; i++) {
      const a = (4 * Math.PI * i) / opt.moves;
      await page.mouse.move(h.x + 12 * Math.sin(a), h.y - 12 * (1 - Math.cos(a)));
      const s = await frame();
      if (s.deforms === before.deforms + 1) deform.push(s.deformMs);
      before = s;
    }
    await page.mouse.up();
    return { navigationMs, loadMs, deform, vertices: stats.vertices ?? null, triangles: stats.triangles, handles: names.length };
  } finally {
    await context.close();
    rmSync(profile, { recursive: true, force: true });
  }
}

const results = builds.map((b) => models.map((m) => ({ ...m, build: b.label, runs: [] })));
for (let r = 0; r < opt.runs; r++) {
  for (let k = 0; k < models.length; k++) {
    for (let b = 0; b < builds.length; b++) {
      const m = results[b][k];
      const out = await once(m, builds[b].server);
      m.runs.push(out);
      console.error(`run ${r + 1}/${opt.runs} ${m.name} (${m.build}): navigation ${out.navigationMs} ms, loadModel ${out.loadMs.toFixed(0)} ms, deform median ${median(out.deform).toFixed(3)} ms (${out.deform.length} moves)`);
    }
  }
}
for (const b of builds) await b.server.close();

const rows = results.flatMap((build) => {
  const base = build[0];
  const baseOpen = median(base.runs.map((x) => x.navigationMs + x.loadMs));
  return build.map((m) => {
    const deform = m.runs.flatMap((x) => x.deform);
    const open = median(m.runs.map((x) => x.navigationMs + x.loadMs));
    return {
      name: m.name,
      build: m.build,
      bytes: m.bytes,
      triangles: m.runs[0].triangles,
      handles: m.runs[0].handles,
      navigationMs: median(m.runs.map((x) => x.navigationMs)),
      loadModelMs: median(m.runs.map((x) => x.loadMs)),
      openToInteractiveMs: open,
      openRatio: open / baseOpen,
      deformMedianMs: median(deform),
      deformP95Ms: quantile(deform, 0.95),
      moves: deform.length,
    };
  });
});
console.log(`# ${opt.backend}, ${opt.runs} runs each (fresh Chromium each), ${opt.moves} moves per drag with every handle offset; medians`);
console.log("| rig | build | file MB | triangles | loadModel ms | navigation + loadModel ms | ratio to the default face | deform ms per move, median (p95) |");
console.log("|---|---|---:|---:|---:|---:|---:|---:|");
for (const r of rows) {
  console.log(`| ${r.name} | ${r.build} | ${(r.bytes / 1e6).toFixed(2)} | ${r.triangles} | ${r.loadModelMs.toFixed(0)} | ${r.openToInteractiveMs.toFixed(0)} | ${r.openRatio.toFixed(2)} | ${r.deformMedianMs.toFixed(3)} (${r.deformP95Ms.toFixed(3)}) |`);
}
if (problems.length) console.log(`console errors: ${problems.length}\n${[...new Set(problems)].join("\n")}`);
writeFileSync(join(ROOT, "target", "bench-heads.json"), JSON.stringify({ backend: opt.backend, runs: opt.runs, moves: opt.moves, rows, problems }, null, 2));
