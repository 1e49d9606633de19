// Soak: a scripted editing session in headless Chromium — drags (finger, pen: pointer events
// dispatched on the canvas), undos and redos (keys, finger taps), mode and view switches, cage toggles, orbits, zooms,
// reference fits — played at once on two fresh pages: the session (memory sampled) and its
// replay (the same recorded actions, same coordinates). Asserts no console error on either,
// JS heap and wasm memory within the bounds below after warm-up, and the replay's pose equal to
// the session's, bit for bit, at every checkpoint and at the end.
//
//   node tests/browser/soak.mjs [--seconds 600] [--seed 1] [--out docs/soak.json]
//   scripts/soak                  (the full 10 minutes, writes docs/soak.json and docs/soak.md)
//
// tests/browser/soak.test.mjs runs a 40-second version in the test command.
import { writeFileSync } from "node:fs";

import { serve } from "./server.mjs";
import { DIST, GL_FLAGS, fingerTap, openBrowser, poseBits, removeProfiles, unexpected } from "./session.mjs";

/** JS heap (used, after a forced GC) may grow at most this much past warm-up, bytes. */
export const JS_HEAP_GROWTH_BOUND = 8 * 2 ** 20;
/** wasm memory (it never shrinks) may grow at most this much past warm-up, bytes. */
export const WASM_GROWTH_BOUND = 16 * 2 ** 20;
/** Warm-up: the first sample taken after this share of the session is the baseline. */
const WARM_UP = 0.2;
/** Drags per burst (a `drags` action). */
const BURST_MIN = 10;
const BURST_MAX = 20;
/** A reference fit (auto-pose, the slowest action) at most this often. */
const FIT_EVERY_MS = 90_000;

/** mulberry32: a small seeded generator, so a session is the same every run. */
function rng(seed) {
  let a = seed >>> 0;
  return () => {
    a = (a + 0x6d2b79f5) >>> 0;
    let t = a;
    t = Math.imul(t ^ (t >>> 15), t | 1);
    t ^= t + Math.imul(t ^ (t >>> 7), t | 61);
    return ((t ^ (t >>> 14)) >>> 0) / 4294967296;
  };
}

const EMPTY = { x: 70, y: 520 }; // a spot off the face (orbits, taps)

async function openEditor(url) {
  const session = await openBrowser(GL_FLAGS);
  await session.page.goto(`${url}?backend=webgl2`);
  await session.page.evaluate(() => window.fatpad.ready);
  return session;
}

const nextFrame = (s) => s.page.evaluate(() => new Promise((r) => requestAnimationFrame(r)));

/**
 * One pointer pressed at `x, y`, moved by `dx, dy` in `steps`, released: pointer events
 * dispatched on the canvas in one go (the wasm's own listeners handle them as they would the
 * browser's), so thousands fit in ten minutes on a loaded machine and none depends on timing.
 */
function strokes(page, list) {
  return page.evaluate((list) => {
    const canvas = document.getElementById("viewport");
    for (const { pointerType, x, y, dx, dy, steps } of list) {
      const fire = (type, px, py, buttons) =>
        canvas.dispatchEvent(
          new PointerEvent(type, {
            bubbles: true, cancelable: true, composed: true, pointerId: 200, pointerType, isPrimary: true,
            clientX: px, clientY: py, button: type === "pointermove" ? -1 : 0, buttons, pressure: buttons ? 0.5 : 0, width: 8, height: 8,
          }),
        );
      fire("pointerdown", x, y, 1);
      for (let i = 1; i <= steps; i++) fire("pointermove", x + (dx * i) / steps, y + (dy * i) / steps, 1);
      fire("pointerup", x + dx, y + dy, 0);
    }
  }, list);
}

/** Plays one recorded action on one page. */
async function play(s, action) {
  const { page } = s;
  switch (action.type) {
    case "drags":
      await strokes(page, action.strokes);
      break;
    case "orbit":
      await strokes(page, [{ pointerType: "touch", ...action }]);
      break;
    case "undo":
      await page.keyboard.press("Control+z");
      break;
    case "redo":
      await page.keyboard.press("Control+Shift+z");
      break;
    case "tap2":
    case "tap3": {
      // Dispatched in the page, so a tap's duration never depends on the machine's load.
      const points = action.type === "tap2" ? [{ x: 300, y: 300 }, { x: 620, y: 320 }] : [{ x: 300, y: 300 }, { x: 480, y: 250 }, { x: 640, y: 320 }];
      await fingerTap(page, points);
      break;
    }
    case "zoom":
      await page.mouse.move(480, 300);
      await page.mouse.wheel(0, action.delta);
      break;
    case "frame":
      await fingerTap(page, [EMPTY], { taps: 2 });
      break;
    case "mode": {
      const want = (await page.evaluate(() => window.fatpad.mode())) === "gc" ? "fatpad" : "gc";
      await page.evaluate((m) => window.fatpad.setMode(m), want);
      break;
    }
    case "view":
      await page.evaluate((v) => window.fatpad.setView(v), action.view);
      break;
    case "cage":
      await page.evaluate(() => window.fatpad.setCage(document.getElementById("cage").getAttribute("aria-pressed") !== "true"));
      break;
    case "symmetry":
      await page.evaluate(() => window.fatpad.setSymmetry(document.getElementById("symmetry").getAttribute("aria-pressed") !== "true"));
      break;
    case "fit":
      await page.evaluate((id) => window.fatpad.setReference(id), action.reference);
      await page.evaluate(() => window.fatpad.autoPose());
      await page.evaluate(() => window.fatpad.setReference(""));
      break;
    default:
      throw new Error(`unknown action ${action.type}`);
  }
  await nextFrame(s);
}

/** The next action, chosen on page `s` (the session) from what is on its screen. */
async function choose(s, random, elapsed, lastFit, fitEvery, [burstMin, burstMax]) {
  const r = random();
  if (elapsed - lastFit > fitEvery) {
    const refs = ["au12", "au2", "sadness", "disgust"];
    return { type: "fit", reference: refs[Math.floor(random() * refs.length)] };
  }
  if (r < 0.55) {
    // A burst of drags (finger or pen; BURST_MIN–BURST_MAX by default) on handles on screen, one undo
    // step each: most of the session's time goes to drags, so ten minutes make thousands.
    const handles = (await s.page.evaluate(() => window.fatpad.handles())).filter((h) => h.visible && h.x > 20 && h.x < 940 && h.y > 90 && h.y < 560);
    if (handles.length === 0) return { type: "frame" };
    const list = [];
    const burst = burstMin + Math.floor(random() * (burstMax - burstMin + 1));
    for (let i = 0; i < burst; i++) {
      const h = handles[Math.floor(random() * handles.length)];
      // 33–45 px in 2 or 3 steps: every step travels past the finger-tap slop (10 px), so
      // whether a step moves the handle never depends on timing (tablet.rs), and the replay is exact.
      const angle = random() * 2 * Math.PI;
      const length = 33 + random() * 12;
      const pointerType = random() < 0.15 ? "pen" : "touch";
      const steps = random() < 0.7 ? 2 : 3;
      list.push({ pointerType, x: h.x, y: h.y, dx: Math.round(length * Math.cos(angle)), dy: Math.round(length * Math.sin(angle)), steps });
    }
    return { type: "drags", strokes: list };
  }
  if (r < 0.68) return { type: "undo" };
  if (r < 0.75) return { type: "redo" };
  if (r < 0.79) return { type: random() < 0.6 ? "tap2" : "tap3" };
  if (r < 0.84) return { type: "orbit", ...EMPTY, dx: Math.round((random() - 0.5) * 80), dy: Math.round((random() - 0.5) * 40), steps: 3 };
  if (r < 0.87) return { type: "frame" };
  if (r < 0.89) return { type: "zoom", delta: random() < 0.5 ? -120 : 120 };
  if (r < 0.92) return { type: "view", view: ["skin", "pads", "heat"][Math.floor(random() * 3)] };
  if (r < 0.94) return { type: "cage" };
  if (r < 0.96) return { type: "symmetry" };
  return { type: "mode" };
}

async function sample(s, t0, actions) {
  await s.cdp.send("HeapProfiler.collectGarbage");
  const heap = await s.cdp.send("Runtime.getHeapUsage");
  const { wasmBytes } = await s.page.evaluate(() => window.fatpad.memory());
  return { seconds: (Date.now() - t0) / 1000, actions, jsHeapUsed: heap.usedSize, jsHeapTotal: heap.totalSize, wasmBytes };
}

/**
 * Runs the session for `seconds` (drags in bursts of `burst` = [min, max]) and returns { samples, counts, actions, checkpoints, pose,
 * failures }. `failures` is empty when every assertion held.
 */
export async function soak({ seconds = 600, seed = 1, sampleEvery = 10, burst = [BURST_MIN, BURST_MAX], log = () => {} } = {}) {
  const server = await serve({ "/": DIST });
  const session = await openEditor(server.url);
  const replay = await openEditor(server.url);
  const random = rng(seed);
  const counts = {};
  const ms = {};
  const samples = [];
  const failures = [];
  let checkpoints = 0;
  let drags = 0;
  try {
    await session.cdp.send("HeapProfiler.enable");
    const t0 = Date.now();
    let lastSample = -Infinity;
    let lastFit = 0;
    let n = 0;
    while (Date.now() - t0 < seconds * 1000) {
      const elapsed = Date.now() - t0;
      if (elapsed - lastSample >= sampleEvery * 1000) {
        samples.push(await sample(session, t0, n));
        lastSample = elapsed;
        log(samples.at(-1));
      }
      const action = await choose(session, random, elapsed, lastFit, Math.min(FIT_EVERY_MS, (seconds * 1000) / 2), burst);
      if (action.type === "fit") lastFit = elapsed;
      const tAction = Date.now();
      await Promise.all([play(session, action), play(replay, action)]);
      counts[action.type] = (counts[action.type] ?? 0) + 1;
      if (action.type === "drags") drags += action.strokes.length;
      ms[action.type] = (ms[action.type] ?? 0) + (Date.now() - tAction);
      n++;
      if (n % 100 === 0) {
        checkpoints++;
        const [a, b] = await Promise.all([poseBits(session.page), poseBits(replay.page)]);
        if (JSON.stringify(a) !== JSON.stringify(b)) {
          failures.push(`after ${n} actions the replay's pose differs from the session's`);
          break;
        }
      }
    }
    samples.push(await sample(session, t0, n));
    const [pose, replayed] = await Promise.all([poseBits(session.page), poseBits(replay.page)]);
    if (JSON.stringify(pose) !== JSON.stringify(replayed)) failures.push("the final pose differs from the replay's");
    const base = samples.find((x) => x.seconds >= seconds * WARM_UP) ?? samples[0];
    const end = samples.at(-1);
    const peakHeap = Math.max(...samples.filter((x) => x.seconds >= base.seconds).map((x) => x.jsHeapUsed));
    if (peakHeap - base.jsHeapUsed > JS_HEAP_GROWTH_BOUND) {
      failures.push(`JS heap grew ${((peakHeap - base.jsHeapUsed) / 2 ** 20).toFixed(2)} MiB after warm-up (bound ${JS_HEAP_GROWTH_BOUND / 2 ** 20} MiB)`);
    }
    if (end.wasmBytes - base.wasmBytes > WASM_GROWTH_BOUND) {
      failures.push(`wasm memory grew ${((end.wasmBytes - base.wasmBytes) / 2 ** 20).toFixed(2)} MiB after warm-up (bound ${WASM_GROWTH_BOUND / 2 ** 20} MiB)`);
    }
    for (const [name, s] of [["session", session], ["replay", replay]]) {
      const bad = unexpected(s.messages);
      if (bad.length) failures.push(`${name} console: ${bad.slice(0, 5).join(" | ")}`);
    }
    const stats = await session.page.evaluate(() => window.fatpad.stats());
    const meanMs = Object.fromEntries(Object.entries(ms).map(([k, v]) => [k, Math.round(v / counts[k])]));
    return { seconds, seed, actions: n, drags, counts, meanMs, checkpoints, samples, base, pose, failures, stats: { manipulations: stats.manipulations, undos: stats.undos, redos: stats.redos, deforms: stats.deforms } };
  } finally {
    await session.close();
    await replay.close();
    await server.close();
    removeProfiles();
  }
}

// Run from the command line.
if (import.meta.url === `file://${process.argv[1]}`) {
  const arg = (name, fallback) => {
    const i = process.argv.indexOf(`--${name}`);
    return i > 0 ? process.argv[i + 1] : fallback;
  };
  const result = await soak({
    seconds: Number(arg("seconds", 600)),
    seed: Number(arg("seed", 1)),
    log: (s) => console.log(`${s.seconds.toFixed(0).padStart(4)} s  ${String(s.actions).padStart(5)} actions  JS heap ${(s.jsHeapUsed / 2 ** 20).toFixed(2)} MiB  wasm ${(s.wasmBytes / 2 ** 20).toFixed(2)} MiB`),
  });
  const out = arg("out", null);
  if (out) writeFileSync(out, JSON.stringify(result, null, 1) + "\n");
  console.log(JSON.stringify({ actions: result.actions, drags: result.drags, counts: result.counts, meanMs: result.meanMs, checkpoints: result.checkpoints, stats: result.stats, failures: result.failures }));
  process.exit(result.failures.length ? 1 : 0);
}
