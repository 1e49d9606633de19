// Shared by the fault, share-link, tablet and soak tests: a fresh Chromium profile on the
// editor, screenshots, touch gestures through Chromium's input pipeline (CDP touch events →
// pointer events with pointerType "touch"), and exact comparison of poses.
import { mkdirSync, mkdtempSync, rmSync, writeFileSync } from "node:fs";
import { tmpdir } from "node:os";
import { dirname, join } from "node:path";
import { fileURLToPath } from "node:url";
import { after, before } from "node:test";
import { chromium } from "playwright-core";

import { BASE_FLAGS, CHROMIUM, WEBGL_FLAGS, WEBGPU_FLAGS, consoleProblem } from "./chromium.mjs";
import { decodePng } from "./png.mjs";
import { serve } from "./server.mjs";

export const ROOT = join(dirname(fileURLToPath(import.meta.url)), "..", "..");
export const DIST = join(ROOT, "dist");
export const OUT = join(ROOT, "tests", "out");
export const GL_FLAGS = [...BASE_FLAGS, ...WEBGL_FLAGS];
export const GPU_FLAGS = [...BASE_FLAGS, ...WEBGPU_FLAGS];
export const BACKENDS = [
  { name: "WebGPU", flags: GPU_FLAGS, query: "?backend=webgpu" },
  { name: "WebGL2", flags: GPU_FLAGS, query: "?backend=webgl2" },
];

const profiles = [];

/** A fresh profile (its own localStorage), a page, its console errors and warnings, a CDP session. */
export async function openBrowser(flags = GL_FLAGS, { viewport = { width: 960, height: 600 }, permissions = [] } = {}) {
  mkdirSync(OUT, { recursive: true });
  const profile = mkdtempSync(join(tmpdir(), "fatpad-chromium-"));
  profiles.push(profile);
  const context = await chromium.launchPersistentContext(profile, {
    executablePath: CHROMIUM, headless: true, args: flags, viewport, hasTouch: true, permissions,
  });
  const page = context.pages()[0] ?? (await context.newPage());
  const messages = [];
  page.on("console", (m) => {
    if (consoleProblem(m)) messages.push({ type: m.type(), text: m.text(), url: m.location()?.url ?? "" });
  });
  page.on("pageerror", (e) => messages.push({ type: "pageerror", text: e.message, url: "" }));
  const cdp = await context.newCDPSession(page);
  const close = async () => {
    await context.close();
  };
  return { context, page, messages, cdp, close };
}

/** Removes the profiles made by `openBrowser`. */
/** Serves dist/ to the tests of the calling file (started before them, stopped after, with
 * the browser profiles removed): `server.url` once they run. */
export function serveDist() {
  let server;
  before(async () => {
    server = await serve({ "/": DIST });
  });
  after(async () => {
    await server?.close();
    removeProfiles();
  });
  return {
    get url() {
      return server.url;
    },
  };
}

/** Counts the page's writes of the autosaved pose: `window.poseWrites`, their times (ms). */
export const countPoseWrites = (page) =>
  page.evaluate(() => {
    window.poseWrites = [];
    const setItem = Storage.prototype.setItem;
    Storage.prototype.setItem = function (k, v) {
      if (String(k).startsWith("fatpad.pose:")) window.poseWrites.push(performance.now());
      return setItem.call(this, k, v);
    };
  });

export function removeProfiles() {
  for (const dir of profiles.splice(0)) rmSync(dir, { recursive: true, force: true });
}

/** The console messages other than those matching one of `allowed` (regexps on the text). */
export function unexpected(messages, allowed = []) {
  return messages.filter((m) => !allowed.some((re) => re.test(m.text))).map((m) => `${m.type}: ${m.text} (${m.url})`);
}

export const frame = (page) => page.evaluate(() => new Promise((r) => requestAnimationFrame(() => requestAnimationFrame(r))));

export async function shot(page, name) {
  await frame(page);
  const png = await page.screenshot();
  writeFileSync(join(OUT, `${name}.png`), png);
  return decodePng(png);
}

/** Mean absolute difference of two decoded screenshots, per channel, 0–255. */
export function meanDiff(a, b) {
  let sum = 0;
  for (let i = 0; i < a.data.length; i++) sum += Math.abs(a.data[i] - b.data[i]);
  return sum / a.data.length;
}

export const handleNamed = (page, name) => page.evaluate((n) => window.fatpad.handles().find((h) => h.name === n), name);

/**
 * Fingers start at `fingers[i].{x, y}` and move by `{dx, dy}` in `steps` (one animation frame
 * each); the touch ends unless `hold`.
 */
export async function touchDrag(page, cdp, fingers, { steps = 10, hold = false } = {}) {
  const at = (t) => fingers.map((f, id) => ({ x: f.x + (f.dx ?? 0) * t, y: f.y + (f.dy ?? 0) * t, id, radiusX: 4, radiusY: 4 }));
  await cdp.send("Input.dispatchTouchEvent", { type: "touchStart", touchPoints: at(0) });
  for (let i = 1; i <= steps; i++) {
    await cdp.send("Input.dispatchTouchEvent", { type: "touchMove", touchPoints: at(i / steps) });
    await page.evaluate(() => new Promise((r) => requestAnimationFrame(r)));
  }
  if (!hold) await cdp.send("Input.dispatchTouchEvent", { type: "touchEnd", touchPoints: [] });
}

/**
 * A tap of `points.length` fingers, all down together then all up, as touch pointer events
 * dispatched on the canvas in one go: their timestamps are microseconds apart whatever the
 * machine's load (through CDP, a "60 ms" tap took 230–330 ms on a loaded 2-core machine, past
 * the 300 ms a finger tap may last). `wobble` moves each finger that many px before it lifts.
 */
export async function fingerTap(page, points, { wobble = 0, taps = 1 } = {}) {
  await page.evaluate(
    ({ points, wobble, taps }) => {
      const canvas = document.getElementById("viewport");
      const fire = (type, p, id, pressed) =>
        canvas.dispatchEvent(
          new PointerEvent(type, {
            bubbles: true, cancelable: true, composed: true, pointerId: id, pointerType: "touch", isPrimary: id === 100,
            clientX: p.x, clientY: p.y, button: type === "pointermove" ? -1 : 0, buttons: pressed ? 1 : 0, width: 8, height: 8, pressure: pressed ? 0.5 : 0,
          }),
        );
      for (let t = 0; t < taps; t++) {
        points.forEach((p, i) => fire("pointerdown", p, 100 + i, true));
        if (wobble) points.forEach((p, i) => fire("pointermove", { x: p.x + (i % 2 ? 0 : wobble), y: p.y + (i % 2 ? wobble : 0) }, 100 + i, true));
        points.forEach((p, i) => fire("pointerup", p, 100 + i, false));
      }
    },
    { points, wobble, taps },
  );
}

/** The pose with every offset as the hex of its f64 bits: equal means equal bit for bit. */
export const poseBits = (page) =>
  page.evaluate(() => {
    const hex = (x) => {
      const v = new DataView(new ArrayBuffer(8));
      v.setFloat64(0, x);
      return v.getBigUint64(0).toString(16).padStart(16, "0");
    };
    const pose = window.fatpad.getPose();
    return Object.fromEntries(Object.entries(pose.handles).map(([k, v]) => [k, v.map(hex)]));
  });
