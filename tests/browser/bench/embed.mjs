// The figures of issue #10 for <fatpad-face> (a benchmark: nothing here is asserted), each side
// by side with the editor in the same run, medians over --runs fresh Chromium profiles:
//
// 1. First frame (ms since navigation, page time): the editor (`fatpad.stats().firstFrameMs`)
//    against a page with one full-window <fatpad-face> on the same public/rig.glb
//    (`stats().firstFrameMs`), on WebGPU and on WebGL2, runs alternated.
// 2. A page with 4 embeds, one interactive: per drag move of the touched one, the synchronous
//    pointermove handler (dispatched PointerEvent, deform included) + its render CPU ms, and the
//    animation-frame interval while dragging; the editor's handler on the same face beside it.
// 3. Per drag move in the editor: the pointermove handler with an empty library and the panel
//    closed against 20 saved expressions and the panel open (what #10 added must cost nothing
//    per drag).
//    And File → Export library (.glb) of those 20 expressions: ms in the page, bytes.
// 4. Shipped gzip of the embed (fatpad-face.js + glue + wasm) against the editor's.
//
//   node tests/browser/bench/embed.mjs [--runs N (5)] [--moves N (60)]     (scripts/bench-embed)
//
// Needs dist/ (scripts/build-web). Prints a table; writes target/bench-embed.json.
import { mkdirSync, mkdtempSync, readFileSync, readdirSync, rmSync, writeFileSync } from "node:fs";
import { tmpdir } from "node:os";
import { dirname, join } from "node:path";
import { fileURLToPath } from "node:url";
import { gzipSync } from "node:zlib";
import { chromium } from "playwright-core";

import { BASE_FLAGS, CHROMIUM, WEBGPU_FLAGS } from "../chromium.mjs";
import { serve } from "../server.mjs";
import { median, quantile } from "./common.mjs";

const HERE = dirname(fileURLToPath(import.meta.url));
const ROOT = join(HERE, "..", "..", "..");
const DIST = join(ROOT, "dist");
const FLAGS = [...BASE_FLAGS, ...WEBGPU_FLAGS];
const VIEWPORT = { width: 960, height: 600 };

const args = process.argv.slice(2);
const opt = { runs: 5, moves: 60 };
for (let i = 0; i < args.length; i++) {
  const v = Number(args[i + 1]);
  if (args[i] === "--runs" && v >= 1) opt.runs = v, i++;
  else if (args[i] === "--moves" && v >= 1) opt.moves = v, i++;
  else throw new Error(`usage: embed.mjs [--runs N] [--moves N] (got ${args[i]})`);
}


// ---- pages ----
const fixtures = mkdtempSync(join(tmpdir(), "fatpad-bench-embed-"));
const page = (body) => `<!doctype html><html lang="en"><head><meta charset="utf-8"><title>bench</title>
<link rel="icon" href="data:,"><link rel="stylesheet" href="/fixtures/pages.css"><script type="module" src="/fatpad-face.js"></script></head><body>${body}</body></html>`;
writeFileSync(join(fixtures, "pages.css"), `body { margin: 0; background: #222; }
.full { display: block; width: 100vw; height: 100vh; border-radius: 0; }
.grid { display: grid; grid-template-columns: 460px 460px; gap: 10px; padding: 10px; }
.grid fatpad-face { width: 460px; height: 280px; }\n`);
for (const backend of ["webgpu", "webgl2"]) {
  writeFileSync(join(fixtures, `one-${backend}.html`), page(`<fatpad-face id="face" class="full" loading="eager" src="/public/rig.glb" backend="${backend}"></fatpad-face>`));
}
writeFileSync(join(fixtures, "four.html"), page(`<div class="grid">${["a", "b", "c", "d"].map((id) =>
  `<fatpad-face id="${id}" src="/public/rig.glb"${id === "d" ? " interactive" : ""}></fatpad-face>`).join("")}</div>`));

const server = await serve({ "/": DIST, "/fixtures/": fixtures });
const notes = {};

async function open(kind) {
  const profile = mkdtempSync(join(tmpdir(), "fatpad-bench-embed-profile-"));
  const context = await chromium.launchPersistentContext(profile, {
    executablePath: CHROMIUM, headless: true, args: FLAGS, viewport: VIEWPORT, deviceScaleFactor: 1, hasTouch: true,
  });
  const p = context.pages()[0] ?? (await context.newPage());
  p.on("console", (m) => {
    if (m.type() === "error" || m.type() === "warning") notes[`${kind}: ${m.text()}`] = (notes[`${kind}: ${m.text()}`] ?? 0) + 1;
  });
  p.on("pageerror", (e) => (notes[`${kind}: pageerror ${e.message}`] = 1));
  return { page: p, close: async () => { await context.close(); rmSync(profile, { recursive: true, force: true }); } };
}

async function editorFirstFrame(backend) {
  const { page: p, close } = await open(`editor ${backend}`);
  try {
    await p.goto(`${server.url}?backend=${backend}`);
    await p.evaluate(() => window.fatpad.ready);
    return await p.evaluate(() => window.fatpad.stats().firstFrameMs);
  } finally {
    await close();
  }
}

async function embedFirstFrame(backend) {
  const { page: p, close } = await open(`embed ${backend}`);
  try {
    await p.goto(`${server.url}fixtures/one-${backend}.html`);
    await p.waitForFunction(() => document.getElementById("face")?.loaded, null, { timeout: 120_000, polling: 50 });
    return await p.evaluate(() => document.getElementById("face").stats().firstFrameMs);
  } finally {
    await close();
  }
}

/** Per move: the synchronous handler of a dispatched pointermove on the editor's canvas
 * (`embed` null) or on the canvas of the <fatpad-face> of id `embed`, then the next animation
 * frame and the view's render CPU ms of it. */
function dragIn(p, embed, points) {
  return p.evaluate(async ({ embed, points }) => {
    const face = embed && document.getElementById(embed);
    const canvas = face ? face.shadowRoot.querySelector("canvas") : document.getElementById("viewport");
    const stats = () => (face ? face.stats() : window.fatpad.stats());
    const r = canvas.getBoundingClientRect();
    const [x0, y0] = points[0];
    const ev = (type, x, y) => new PointerEvent(type, {
      pointerId: 7, pointerType: "touch", isPrimary: true, buttons: type === "pointerup" ? 0 : 1, button: type === "pointermove" ? -1 : 0,
      clientX: r.left + x, clientY: r.top + y, bubbles: true, cancelable: true, composed: true, width: 10, height: 10, pressure: 0.5,
    });
    canvas.dispatchEvent(ev("pointerdown", x0, y0));
    await new Promise((f) => requestAnimationFrame(f));
    const handler = [], render = [], interval = [];
    let last = performance.now();
    for (const [x, y] of points.slice(1)) {
      const t0 = performance.now();
      canvas.dispatchEvent(ev("pointermove", x, y));
      handler.push(performance.now() - t0);
      const t = await new Promise((f) => requestAnimationFrame(f));
      interval.push(t - last);
      last = t;
      await new Promise((f) => setTimeout(f, 0)); // the view's own frame ran in that animation frame
      render.push(stats().frameMs);
    }
    canvas.dispatchEvent(ev("pointerup", ...points[points.length - 1]));
    return { handler, render, interval };
  }, { embed, points });
}

/** A small circle of `n` points around (x, y) in canvas CSS px. */
const circle = (x, y, n) => Array.from({ length: n + 1 }, (_, i) => {
  const a = (4 * Math.PI * i) / n;
  return [x + 10 * Math.sin(a), y - 10 * (1 - Math.cos(a))];
});

async function fourEmbedsDrag() {
  const { page: p, close } = await open("four embeds");
  try {
    await p.goto(`${server.url}fixtures/four.html`);
    await p.waitForFunction(() => [...document.querySelectorAll("fatpad-face")].every((f) => f.loaded), null, { timeout: 120_000, polling: 100 });
    const h = await p.evaluate(() => {
      const d = document.getElementById("d");
      const r = d.shadowRoot.querySelector("canvas").getBoundingClientRect();
      const handle = d.handles().find((x) => x.name === "brow.L.outer");
      return { x: handle.x - r.left, y: handle.y - r.top, backend: d.stats().backend };
    });
    const out = await dragIn(p, "d", circle(h.x, h.y, opt.moves));
    const moved = await p.evaluate(() => Object.keys(document.getElementById("d").getPose().handles).length);
    if (!moved) throw new Error("the drag on the interactive embed moved no handle");
    return { ...out, backend: h.backend };
  } finally {
    await close();
  }
}

async function editorDrag(withLibrary) {
  const { page: p, close } = await open(`editor drag ${withLibrary ? "library" : "plain"}`);
  try {
    await p.goto(`${server.url}?backend=webgpu`);
    await p.evaluate(() => window.fatpad.ready);
    if (withLibrary) {
      await p.evaluate(() => {
        const names = window.fatpad.handles().map((h) => h.name);
        for (let i = 0; i < 20; i++) {
          const handles = {};
          names.slice(i, i + 6).forEach((n, k) => (handles[n] = [0.001 * Math.sin(i + k), 0.003 * Math.cos(i + k), 0.001]));
          window.fatpad.setPose({ handles });
          window.fatpad.saveExpression(`expression ${i + 1}`);
        }
        window.fatpad.reset();
        document.getElementById("library-toggle").click();
      });
    }
    const h = await p.evaluate(() => {
      const r = document.getElementById("viewport").getBoundingClientRect();
      const c = { x: r.left + r.width / 2, y: r.top + r.height / 2 };
      const hs = window.fatpad.handles().filter((x) => x.visible);
      hs.sort((a, b) => Math.hypot(a.x - c.x, a.y - c.y) - Math.hypot(b.x - c.x, b.y - c.y));
      return { x: hs[0].x - r.left, y: hs[0].y - r.top };
    });
    const out = await dragIn(p, null, circle(h.x, h.y, opt.moves));
    const moved = await p.evaluate(() => Object.keys(window.fatpad.getPose().handles).length);
    if (!moved) throw new Error("the editor drag moved no handle");
    if (withLibrary) {
      // File → Export library (.glb) of the 20 expressions, worker warm: click-to-bytes ms.
      Object.assign(out, await p.evaluate(async () => {
        await window.fatpad.exportLibraryGlb();
        const ms = [];
        let bytes = 0;
        for (let i = 0; i < 3; i++) {
          const t0 = performance.now();
          bytes = (await window.fatpad.exportLibraryGlb()).length;
          ms.push(performance.now() - t0);
        }
        return { libraryMs: ms, libraryBytes: bytes };
      }));
    }
    return out;
  } finally {
    await close();
  }
}

function sizes() {
  const gz = (name) => gzipSync(readFileSync(join(DIST, name)), { level: 9 }).length;
  const files = readdirSync(DIST);
  const glue = files.find((f) => /^fatpad-web-.*\.js$/.test(f));
  // The page's wasm, not the rig worker's fatpad-rig_bg.wasm (which sorts first).
  const wasm = files.find((f) => /^fatpad-web-.*_bg\.wasm$/.test(f));
  const core = gz(glue) + gz(wasm);
  const editorJs = ["app.js", "library.js", "compute.js", "worker.js", "share.js", "tablet.js"].filter((f) => files.includes(f));
  return {
    embed: gz("fatpad-face.js") + core,
    editor: editorJs.reduce((s, f) => s + gz(f), 0) + core,
    editorFiles: editorJs,
  };
}

// ---- main ----
const result = { runs: opt.runs, moves: opt.moves, firstFrame: {}, chromium: "" };
try {
  for (const backend of ["webgpu", "webgl2"]) {
    const editor = [], embed = [];
    for (let r = 0; r < opt.runs; r++) {
      process.stderr.write(`first frame ${backend} ${r + 1}/${opt.runs}\n`);
      editor.push(await editorFirstFrame(backend));
      embed.push(await embedFirstFrame(backend));
    }
    result.firstFrame[backend] = { editor, embed };
  }
  const runs = Math.max(1, Math.min(opt.runs, 3));
  result.four = [];
  result.editorPlain = [];
  result.editorLibrary = [];
  for (let r = 0; r < runs; r++) {
    process.stderr.write(`drags ${r + 1}/${runs}\n`);
    result.four.push(await fourEmbedsDrag());
    result.editorPlain.push(await editorDrag(false));
    result.editorLibrary.push(await editorDrag(true));
  }
} finally {
  await server.close();
  rmSync(fixtures, { recursive: true, force: true });
}
result.sizes = sizes();

const f = (x, d = 1) => (Number.isFinite(x) ? x.toFixed(d) : "-");
const all = (rs, key) => rs.flatMap((r) => r[key]);
console.log(`\n<fatpad-face> figures (issue #10): medians, ${opt.runs} fresh profiles per first-frame cell, ${result.four.length} × ${opt.moves} drag moves\n`);
console.log("first frame, ms since navigation      editor   <fatpad-face>   ratio");
for (const [backend, { editor, embed }] of Object.entries(result.firstFrame)) {
  console.log(`  ${backend.padEnd(36)} ${f(median(editor), 0).padStart(6)}   ${f(median(embed), 0).padStart(13)}   ${f(median(embed) / median(editor), 2).padStart(5)}`);
}
const four = result.four;
const cpu = four.flatMap((r) => r.handler.map((h, i) => h + r.render[i]));
console.log(`\nper drag move, ms (median / p95)        handler          render      handler+render   frame interval`);
console.log(`  touched embed, 4 on the page (${four[0].backend})  ${f(median(all(four, "handler")), 2)} / ${f(quantile(all(four, "handler"), 0.95), 2)}     ${f(median(all(four, "render")), 2)} / ${f(quantile(all(four, "render"), 0.95), 2)}     ${f(median(cpu), 2)} / ${f(quantile(cpu, 0.95), 2)}       ${f(median(all(four, "interval")), 1)}`);
for (const [label, rs] of [["editor, empty library", result.editorPlain], ["editor, 20 saved + panel open", result.editorLibrary]]) {
  const c = rs.flatMap((r) => r.handler.map((h, i) => h + r.render[i]));
  console.log(`  ${label.padEnd(37)} ${f(median(all(rs, "handler")), 2)} / ${f(quantile(all(rs, "handler"), 0.95), 2)}     ${f(median(all(rs, "render")), 2)} / ${f(quantile(all(rs, "render"), 0.95), 2)}     ${f(median(c), 2)} / ${f(quantile(c, 0.95), 2)}       ${f(median(all(rs, "interval")), 1)}`);
}
const lib = result.editorLibrary.flatMap((r) => r.libraryMs);
console.log(`\nlibrary .glb of 20 expressions (File → Export library, worker warm): ${f(median(lib), 0)} ms median of ${lib.length} (target ≤ 500), ${f(result.editorLibrary[0].libraryBytes / 1024, 0)} KB (rig.glb ${f(readFileSync(join(DIST, "public", "rig.glb")).length / 1024, 0)} KB)`);
const s = result.sizes;
console.log(`\nshipped gzip: embed ${f(s.embed / 1024, 0)} KB (fatpad-face.js + glue + wasm), editor ${f(s.editor / 1024, 0)} KB (${s.editorFiles.join(", ")} + glue + wasm), ratio ${f(s.embed / s.editor, 3)}`);
const noted = Object.entries(notes);
if (noted.length) console.log(`\nconsole warnings/errors:\n${noted.map(([t, n]) => `  ${n}× ${t}`).join("\n")}`);
mkdirSync(join(ROOT, "target"), { recursive: true });
writeFileSync(join(ROOT, "target", "bench-embed.json"), JSON.stringify(result, null, 1));
