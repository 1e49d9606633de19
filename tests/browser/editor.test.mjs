// End-to-end: posing the default face's rig (public/rig.glb) with touch in headless Chromium,
// on WebGPU and on WebGL2. Build first: scripts/build-web. Run: node --test tests/browser/
// Prints the figures it measures (deform and frame ms per drag event, software rendering).
import { after, before, describe, test } from "node:test";
import assert from "node:assert/strict";
import { mkdirSync, mkdtempSync, readFileSync, rmSync, writeFileSync } from "node:fs";
import { tmpdir } from "node:os";
import { dirname, join } from "node:path";
import { fileURLToPath } from "node:url";
import { chromium } from "playwright-core";

import { writeFixtures } from "./fixtures.mjs";
import { decodePng, pixel } from "./png.mjs";
import { serve } from "./server.mjs";

const ROOT = join(dirname(fileURLToPath(import.meta.url)), "..", "..");
const DIST = join(ROOT, "dist");
const OUT = join(ROOT, "tests", "out");
const CHROMIUM = process.env.CHROMIUM ?? "/usr/bin/chromium";
const BASE_FLAGS = [
  "--headless=new", "--no-sandbox", "--disable-background-networking", "--disable-component-update",
  "--disable-sync", "--no-first-run", "--disable-quic", "--use-angle=swiftshader",
];
const WEBGPU_FLAGS = ["--enable-unsafe-webgpu", "--enable-features=Vulkan", "--use-vulkan=swiftshader", "--enable-unsafe-swiftshader"];
const RUNS = [
  { name: "WebGPU", flags: [...BASE_FLAGS, ...WEBGPU_FLAGS], query: "" },
  { name: "WebGL2", flags: [...BASE_FLAGS, ...WEBGPU_FLAGS], query: "?backend=webgl2" },
];
/** The skin point may miss the finger by this much, CSS px (sub-pixel solve, f32 projection). */
const FOLLOW_PX = 3;

let server;
let fixtures;
const profiles = [];

before(async () => {
  mkdirSync(OUT, { recursive: true });
  fixtures = mkdtempSync(join(tmpdir(), "fatpad-fixtures-"));
  writeFixtures(fixtures);
  server = await serve({ "/": DIST, "/fixtures/": fixtures });
});

after(async () => {
  await server?.close();
  for (const dir of [fixtures, ...profiles]) if (dir) rmSync(dir, { recursive: true, force: true });
});

async function open(flags, viewport = { width: 960, height: 600 }) {
  const profile = mkdtempSync(join(tmpdir(), "fatpad-chromium-"));
  profiles.push(profile);
  const context = await chromium.launchPersistentContext(profile, {
    executablePath: CHROMIUM, headless: true, args: flags, viewport, hasTouch: true,
  });
  const page = context.pages()[0] ?? (await context.newPage());
  const messages = [];
  page.on("console", (m) => {
    if (m.type() === "error" || m.type() === "warning") messages.push(`${m.type()}: ${m.text()}`);
  });
  page.on("pageerror", (e) => messages.push(`pageerror: ${e.message}`));
  const cdp = await context.newCDPSession(page);
  return { context, page, messages, cdp };
}

const frame = (page) => page.evaluate(() => new Promise((r) => requestAnimationFrame(() => requestAnimationFrame(r))));

async function shot(page, name) {
  await frame(page);
  const png = await page.screenshot();
  writeFileSync(join(OUT, `${name}.png`), png);
  return decodePng(png);
}

const handle = (page, name) => page.evaluate((n) => window.fatpad.handles().find((h) => h.name === n), name);

/**
 * A touch gesture through Chromium's input pipeline (touch → pointer events, pointerType
 * "touch"): fingers start at `from` points and move by `by` in `steps`. Ends the touch unless
 * `hold`. Returns the wall ms of each move (dispatch until the next animation frame).
 */
async function touchDrag(page, cdp, fingers, { steps = 10, hold = false } = {}) {
  const at = (t) => fingers.map((f, id) => ({ x: f.x + f.dx * t, y: f.y + f.dy * t, id, radiusX: 4, radiusY: 4 }));
  await cdp.send("Input.dispatchTouchEvent", { type: "touchStart", touchPoints: at(0) });
  const wall = [];
  for (let i = 1; i <= steps; i++) {
    const t0 = performance.now();
    await cdp.send("Input.dispatchTouchEvent", { type: "touchMove", touchPoints: at(i / steps) });
    await page.evaluate(() => new Promise((r) => requestAnimationFrame(r)));
    wall.push(performance.now() - t0);
  }
  if (!hold) await cdp.send("Input.dispatchTouchEvent", { type: "touchEnd", touchPoints: [] });
  return wall;
}

const release = (cdp) => cdp.send("Input.dispatchTouchEvent", { type: "touchEnd", touchPoints: [] });

/** Render vertices whose position differs between two Float32Arrays (x, y, z each). */
function movedVertices(a, b) {
  const out = [];
  for (let v = 0; v < a.length / 3; v++) {
    if (a[3 * v] !== b[3 * v] || a[3 * v + 1] !== b[3 * v + 1] || a[3 * v + 2] !== b[3 * v + 2]) out.push(v);
  }
  return out;
}

const positions = (page) => page.evaluate(() => Array.from(window.fatpad.positions()));
const mean = (xs) => xs.reduce((a, b) => a + b, 0) / Math.max(xs.length, 1);

for (const run of RUNS) {
  describe(`editor on ${run.name}`, () => {
    test("touch drags pose the face directly, undo is exact, symmetry mirrors, the pose survives a reload", async () => {
      const { context, page, messages, cdp } = await open(run.flags);
      const slug = run.name.toLowerCase();
      try {
        await page.goto(server.url + run.query);
        assert.equal(await page.evaluate(() => window.fatpad.ready), run.name);
        assert.equal(await page.isHidden("#error"), true, await page.textContent("#error"));
        const stats0 = await page.evaluate(() => window.fatpad.stats());
        assert.equal(stats0.handles, 55);
        console.log(`# ${run.name}: public/rig.glb read in ${stats0.readMs.toFixed(1)} ms (no geodesic, no Green coordinate)`);
        const rest = await page.evaluate(() => Array.from(window.fatpad.restPositions()));
        assert.deepEqual(await positions(page), rest, "opens at the rest pose");
        const handles = await page.evaluate(() => window.fatpad.handles());
        assert.ok(handles.filter((h) => h.visible).length > 30, "most handles face the camera");
        assert.equal(await page.locator("#handles .handle:not(.away)").count(), handles.filter((h) => h.visible).length);
        await shot(page, `editor-${slug}-rest`);

        // One finger on the outer left brow, up by 24 px: the skin point follows the finger.
        const name = "brow.L.outer";
        const h0 = await handle(page, name);
        assert.ok(h0.visible, JSON.stringify(h0));
        const wall = await touchDrag(page, cdp, [{ x: h0.x, y: h0.y, dx: 6, dy: -24 }], { hold: true });
        const held = await handle(page, name);
        assert.ok(held.held, "the handle is held while the finger is down");
        const miss = Math.hypot(held.x - (h0.x + 6), held.y - (h0.y - 24));
        assert.ok(miss < FOLLOW_PX, `skin point ${miss.toFixed(2)} px from the finger`);
        console.log(`# ${run.name}: after a 25 px touch drag the skin point is ${miss.toFixed(2)} px from the finger`);
        const heldShot = await shot(page, `editor-${slug}-held`);
        // The red marker sits on the skin point; the pad around it is tinted blue.
        const red = pixel(heldShot, Math.round(held.x), Math.round(held.y));
        assert.ok(red[0] > 180 && red[1] < 90 && red[2] < 90, `marker colour ${red}`);
        await release(cdp);
        await frame(page);
        const stats = await page.evaluate(() => window.fatpad.stats());
        console.log(`# ${run.name}: per drag event ${mean(wall).toFixed(1)} ms wall (touch dispatch → next frame), ` +
          `deform ${stats.deformMsMean.toFixed(2)} ms mean (solve + deform + upload, last ${stats.deformMs.toFixed(2)}), ` +
          `frame ${stats.frameMsMean.toFixed(2)} ms CPU mean, ${stats.deforms} deforms, headless software rendering`);
        assert.equal(stats.manipulations, 1);

        const dragged = await positions(page);
        const moved = movedVertices(rest, dragged);
        const pad = new Set(await page.evaluate((n) => Array.from(window.fatpad.padVertices(n)), name));
        assert.ok(moved.length > 10, `${moved.length} vertices moved`);
        assert.deepEqual(moved.filter((v) => !pad.has(v)), [], "only the handle's pad moves");
        const twinName = h0.twin;
        assert.ok(twinName && twinName !== name);
        const twin0 = await handle(page, twinName);

        // Undo (Ctrl+Z) gives back the rest mesh bit for bit; redo (button) the pose.
        await page.keyboard.press("Control+z");
        assert.deepEqual(await positions(page), rest, "undo restores the rest mesh exactly");
        await page.click("#redo");
        assert.deepEqual(await positions(page), dragged, "redo restores the pose");
        await page.keyboard.press("Control+Shift+z"); // nothing left to redo: no change
        assert.deepEqual(await positions(page), dragged);

        // Symmetry: dragging the left brow moves the right one mirrored.
        await page.click("#symmetry");
        assert.equal(await page.getAttribute("#symmetry", "aria-pressed"), "true");
        const h1 = await handle(page, name);
        await touchDrag(page, cdp, [{ x: h1.x, y: h1.y, dx: 0, dy: -12 }]);
        const twin1 = await handle(page, twinName);
        assert.ok(twin1.y < twin0.y - 6, `twin moved ${(twin0.y - twin1.y).toFixed(1)} px up`);
        const pose = await page.evaluate(() => window.fatpad.getPose());
        const [a, b] = [pose.handles[name], pose.handles[twinName]];
        assert.ok(Math.abs(a[0] + b[0]) < 1e-5 && Math.abs(a[1] - b[1]) < 1e-5, `mirrored offsets ${a} ${b}`);
        await page.click("#symmetry");

        // Two fingers on two handles drag both at once (one undo step).
        const pair = handles.filter((h) => h.visible && h.name !== name && h.name !== twinName && h.twin && h.twin !== h.name);
        const p = pair[0];
        const q = handles.find((h) => h.name === p.twin);
        const [pa, qa] = [await handle(page, p.name), await handle(page, q.name)];
        await touchDrag(page, cdp, [{ x: pa.x, y: pa.y, dx: -8, dy: 0 }, { x: qa.x, y: qa.y, dx: 8, dy: 0 }], { steps: 6, hold: true });
        const [pb, qb] = [await handle(page, p.name), await handle(page, q.name)];
        assert.ok(pb.held && qb.held, "both handles held");
        await shot(page, `editor-${slug}-two-fingers`);
        await release(cdp);
        const [pc, qc] = [await handle(page, p.name), await handle(page, q.name)];
        assert.ok(pc.x < pa.x - 4 && qc.x > qa.x + 4, `${p.name} ${pa.x}→${pc.x}, ${q.name} ${qa.x}→${qc.x}`);

        // A pen works like a finger (Chromium's pen input: pointerType "pen").
        const penHandle = handles.find((h) => h.visible && h.name.startsWith("chin"));
        const pen0 = await handle(page, penHandle.name);
        const pen = (type, x, y) => cdp.send("Input.dispatchMouseEvent", { type, x, y, button: "left", buttons: type === "mouseReleased" ? 0 : 1, clickCount: 1, pointerType: "pen" });
        await pen("mousePressed", pen0.x, pen0.y);
        for (let i = 1; i <= 5; i++) await pen("mouseMoved", pen0.x, pen0.y + 2 * i);
        await pen("mouseReleased", pen0.x, pen0.y + 10);
        const pen1 = await handle(page, penHandle.name);
        assert.ok(Math.hypot(pen1.x - pen0.x, pen1.y - pen0.y - 10) < FOLLOW_PX, `pen: ${penHandle.name} at ${pen1.x},${pen1.y}`);
        assert.equal(await page.isDisabled("#undo"), false);
        assert.equal(await page.isDisabled("#redo"), true);

        // A broken file or a plain glTF without a rig: a readable message, the pose kept.
        const before = await positions(page);
        const poseBefore = await page.evaluate(() => window.fatpad.getPose());
        for (const [file, expected] of [
          ["broken.glb", /Could not read the model “broken\.glb”/],
          ["blob.glb", /no fatpad rig/],
        ]) {
          await page.setInputFiles("#model-file", { name: file, mimeType: "model/gltf-binary", buffer: readFileSync(join(fixtures, file)) });
          await page.waitForSelector("#error:not([hidden])");
          assert.match(await page.textContent("#error"), expected);
          assert.equal(await page.locator("#error *").count(), 0, "text, not markup");
          assert.deepEqual(await positions(page), before);
        }
        // Dropped on the page: the same.
        await page.evaluate(() => {
          const dt = new DataTransfer();
          dt.items.add(new File([new Uint8Array([103, 108, 84, 70, 2, 0, 0, 0, 9, 9])], "dropped<b>.glb"));
          document.dispatchEvent(new DragEvent("drop", { dataTransfer: dt, bubbles: true, cancelable: true }));
        });
        await page.waitForFunction(() => /Could not read the model “dropped<b>\.glb”/.test(document.getElementById("error").textContent));
        assert.equal(await page.locator("#error *").count(), 0, "text, not markup");
        assert.deepEqual(await positions(page), before);
        // The same through the API: loadModel rejects with the message, the face stays.
        const rejected = await page.evaluate(() => window.fatpad.loadModel("fixtures/blob.glb").then(() => "resolved", (e) => e.message));
        assert.match(rejected, /Could not read the model “fixtures\/blob\.glb”: this glTF has no fatpad rig/);
        assert.deepEqual(await positions(page), before);
        await shot(page, `editor-${slug}-bad-file`);
        // A bad pose file: refused, pose kept.
        await page.setInputFiles("#pose-file", { name: "pose.json", mimeType: "application/json", buffer: Buffer.from('{"handles": {"nope": [0, 0, 0]}}') });
        await page.waitForFunction(() => /handle this face does not have: nope/.test(document.getElementById("error").textContent));
        assert.deepEqual(await page.evaluate(() => window.fatpad.getPose()), poseBefore);

        // Export downloads the pose file.
        const [download] = await Promise.all([page.waitForEvent("download"), page.click("#export-pose")]);
        assert.equal(download.suggestedFilename(), "pose.json");
        assert.deepEqual(JSON.parse(readFileSync(await download.path(), "utf8")), poseBefore);
        // Reload: the autosaved pose comes back.
        await page.reload();
        assert.equal(await page.evaluate(() => window.fatpad.ready), run.name);
        assert.deepEqual(await page.evaluate(() => window.fatpad.getPose()), poseBefore);
        assert.deepEqual(await positions(page), before, "the same mesh after the reload");
        // loadModel of a rig resolves and keeps the pose autosaved for that URL.
        await page.evaluate(() => window.fatpad.loadModel("public/rig.glb"));
        assert.equal(await page.isHidden("#error"), true);
        assert.deepEqual(await page.evaluate(() => window.fatpad.getPose()), poseBefore);
        // Reset (undoable) and setPose through the API.
        await page.click("#reset");
        assert.deepEqual(await positions(page), rest);
        await page.evaluate(() => window.fatpad.undo());
        assert.deepEqual(await positions(page), before);
        await page.evaluate((n) => window.fatpad.setPose({ handles: { [n]: [0, 0.004, 0] } }), name);
        assert.deepEqual(await page.evaluate(() => window.fatpad.getPose()), { handles: { [name]: [0, 0.004, 0] } });
        const nan = await page.evaluate((n) => {
          try {
            window.fatpad.setPose({ handles: { [n]: [NaN, 0, 0] } });
            return "accepted";
          } catch (e) {
            return e.message;
          }
        }, name);
        assert.match(nan, /not a finite number/);

        const unexpected = messages.filter((m) => !/Failed to load resource/.test(m));
        assert.deepEqual(unexpected, [], "console errors or warnings");
      } finally {
        await context.close();
      }
    });
  });
}

test("a panic in the wasm shows a message and the autosaved pose survives it", async () => {
  const { context, page, messages } = await open([...BASE_FLAGS]);
  try {
    await page.goto(`${server.url}?backend=webgl2`);
    await page.evaluate(() => window.fatpad.ready);
    const pose = { handles: { "brow.R.outer": [0, 0.003, 0.001] } };
    await page.evaluate((p) => window.fatpad.setPose(p), pose);
    const thrown = await page.evaluate(() => {
      try {
        window.fatpad.handle.panic_for_tests();
        return "no panic";
      } catch (e) {
        return String(e);
      }
    });
    assert.notEqual(thrown, "no panic");
    assert.equal(await page.isVisible("#error"), true);
    assert.match(await page.textContent("#error"), /fatpad stopped because of an internal error.*panic_for_tests/s);
    assert.equal(await page.evaluate(() => window.fatpad.hasPanicked()), true);
    await shot(page, "editor-panic");
    await page.reload();
    await page.evaluate(() => window.fatpad.ready);
    assert.deepEqual(await page.evaluate(() => window.fatpad.getPose()), pose);
    // The panic itself is logged (console_error_panic_hook) and surfaces as an exception.
    const unexpected = messages.filter((m) => !/panic_for_tests|unreachable|RuntimeError/.test(m));
    assert.deepEqual(unexpected, []);
  } finally {
    await context.close();
  }
});

test("phone layout: large controls along the top, the face clear of them", async () => {
  const { context, page, messages } = await open([...BASE_FLAGS], { width: 390, height: 844 });
  try {
    await page.goto(`${server.url}?backend=webgl2`);
    await page.evaluate(() => window.fatpad.ready);
    const boxes = await page.$$eval("#toolbar button", (bs) => bs.map((b) => b.getBoundingClientRect().toJSON()));
    for (const b of boxes) assert.ok(b.width >= 44 && b.height >= 44, JSON.stringify(b));
    assert.ok(Math.max(...boxes.map((b) => b.bottom)) < 844 * 0.25, "controls stay in the top quarter");
    await shot(page, "editor-phone");
    assert.deepEqual(messages, []);
  } finally {
    await context.close();
  }
});
