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
import validator from "gltf-validator";

import { BASE_FLAGS, CHROMIUM, WEBGL_FLAGS, WEBGPU_FLAGS, consoleProblem } from "./chromium.mjs";
import { writeFixtures } from "./fixtures.mjs";
import { decodePng, pixel } from "./png.mjs";
import { serve } from "./server.mjs";

const ROOT = join(dirname(fileURLToPath(import.meta.url)), "..", "..");
const DIST = join(ROOT, "dist");
const OUT = join(ROOT, "tests", "out");
/** WebGL2 alone (no WebGPU flags): what a browser without WebGPU offers. */
const GL_FLAGS = [...BASE_FLAGS, ...WEBGL_FLAGS];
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
    if (consoleProblem(m)) messages.push(`${m.type()}: ${m.text()}${/^Failed to load resource/.test(m.text()) ? ` (${m.location()?.url})` : ""}`);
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

/** POSITION of the first primitive of a .glb, as a Float32Array. */
function glbPositions(bytes) {
  const buf = Buffer.from(bytes);
  const jsonLength = buf.readUInt32LE(12);
  const json = JSON.parse(buf.toString("utf8", 20, 20 + jsonLength));
  const binStart = 20 + jsonLength + 8;
  const accessor = json.accessors[json.meshes[0].primitives[0].attributes.POSITION];
  const view = json.bufferViews[accessor.bufferView];
  const start = binStart + (view.byteOffset ?? 0) + (accessor.byteOffset ?? 0);
  const out = new Float32Array(accessor.count * 3);
  const stride = view.byteStride ?? 12;
  for (let v = 0; v < accessor.count; v++) for (let k = 0; k < 3; k++) out[3 * v + k] = buf.readFloatLE(start + v * stride + 4 * k);
  return out;
}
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
        assert.equal(stats0.handles, 61);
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
        // 12 px: past the 10 px a finger may wander in a two-finger tap (tablet.rs).
        await touchDrag(page, cdp, [{ x: pa.x, y: pa.y, dx: -12, dy: 0 }, { x: qa.x, y: qa.y, dx: 12, dy: 0 }], { steps: 6, hold: true });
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

        // A broken file: a readable message, the pose kept.
        const before = await positions(page);
        const poseBefore = await page.evaluate(() => window.fatpad.getPose());
        await page.setInputFiles("#model-file", { name: "broken.glb", mimeType: "model/gltf-binary", buffer: readFileSync(join(fixtures, "broken.glb")) });
        await page.waitForSelector("#error:not([hidden])");
        assert.match(await page.textContent("#error"), /Could not read the model “broken\.glb”/);
        assert.equal(await page.locator("#error *").count(), 0, "text, not markup");
        assert.deepEqual(await positions(page), before);
        // A plain glTF without a rig opens the rig panel (web/rigging.js); the open face and
        // its pose stay until a rig is made; Cancel closes the panel.
        const openedBefore = await page.evaluate(() => window.fatpad.rigging.opened);
        await page.setInputFiles("#model-file", { name: "blob.glb", mimeType: "model/gltf-binary", buffer: readFileSync(join(fixtures, "blob.glb")) });
        await page.waitForFunction((n) => window.fatpad.rigging.opened > n, openedBefore, { timeout: 60_000 });
        assert.equal(await page.isHidden("#rig-panel"), false);
        assert.deepEqual(await positions(page), before);
        assert.deepEqual(await page.evaluate(() => window.fatpad.getPose()), poseBefore);
        await page.click("#rig-cancel");
        await page.waitForFunction(() => document.getElementById("rig-panel").hidden);
        assert.deepEqual(await positions(page), before);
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
        await page.click("#file-toggle");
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

        // No resource fails to load in these tests (every file they open is served), so no
        // "Failed to load resource" is expected either: any console error or warning fails.
        assert.deepEqual(messages, [], "console errors or warnings");
      } finally {
        await context.close();
      }
    });

    test("pad map, heat map, cage, plain GC on the same pose, mesh export, session figures", async () => {
      const { context, page, messages, cdp } = await open(run.flags);
      const slug = run.name.toLowerCase();
      try {
        await page.goto(server.url + run.query);
        assert.equal(await page.evaluate(() => window.fatpad.ready), run.name);
        const rest = await page.evaluate(() => Array.from(window.fatpad.restPositions()));
        const name = "brow.L.outer";
        const h0 = await handle(page, name);
        const skin = await shot(page, `editor-${slug}-skin`);
        // The pixel under the handle and one on the cheek, where the pad map and heat map differ.
        const spots = [[Math.round(h0.x), Math.round(h0.y) + 4], [480, 360]];

        await page.selectOption("#view", "pads");
        const pads = await shot(page, `editor-${slug}-pads`);
        const differs = (a, b) => spots.some(([x, y]) => pixel(a, x, y).some((c, k) => Math.abs(c - pixel(b, x, y)[k]) > 20));
        assert.ok(differs(pads, skin), "the pad map recolours the face");
        assert.equal(await page.evaluate(() => window.fatpad.stats().view), "pads");

        // Heat map at rest: static, so dark blue everywhere on the face.
        await page.selectOption("#view", "heat");
        assert.equal(await page.isVisible("#legend"), true);
        let heat = await shot(page, `editor-${slug}-heat-rest`);
        for (const [x, y] of spots) {
          const [r, g, b] = pixel(heat, x, y);
          assert.ok(b > r && b > g && r < 90, `static skin is dark blue, got ${[r, g, b]} at ${x},${y}`);
        }
        // A drag warms the dragged pad; far away it stays blue.
        await touchDrag(page, cdp, [{ x: h0.x, y: h0.y, dx: 0, dy: -30 }]);
        heat = await shot(page, `editor-${slug}-heat`);
        const h1 = await handle(page, name);
        const warm = pixel(heat, Math.round(h1.x), Math.round(h1.y) + 6);
        assert.ok(warm[0] > warm[2] || warm[1] > warm[2], `moved skin is warm, got ${warm}`);
        const [r, g, b] = pixel(heat, 480, 420);
        assert.ok(b > r && b > g, `the chin stays blue under a brow drag, got ${[r, g, b]}`);

        // The cage wireframe: orange lines appear.
        await page.selectOption("#view", "skin");
        await page.click("#cage");
        const cage = await shot(page, `editor-${slug}-cage`);
        let orange = 0;
        for (let y = 0; y < cage.height; y += 2) {
          for (let x = 0; x < cage.width; x += 2) {
            const [cr, cg, cb] = pixel(cage, x, y);
            if (cr > 200 && cg > 90 && cg < 190 && cb < 70) orange++;
          }
        }
        assert.ok(orange > 200, `${orange} orange cage pixels`);
        await page.click("#cage");

        // Plain GC on the same pose: vertices outside the pad move too; back to Fat Pad exactly.
        const fatpad = await positions(page);
        const poseFatPad = await page.evaluate(() => window.fatpad.getPose());
        const pad = new Set(await page.evaluate((n) => Array.from(window.fatpad.padVertices(n)), name));
        // Progress is shown while the worker computes (recorded as the line changes).
        await page.evaluate(() => {
          window.progressSeen = [];
          const line = document.getElementById("progress-line");
          new MutationObserver(() => window.progressSeen.push(line.textContent)).observe(line, { childList: true, characterData: true, subtree: true });
        });
        const t0 = Date.now();
        await page.click("#mode");
        await page.waitForFunction(() => window.fatpad.stats().mode === "gc", null, { timeout: 120_000 });
        console.log(`# ${run.name}: plain-GC coordinates computed in the worker in ${((Date.now() - t0) / 1000).toFixed(1)} s`);
        assert.equal(await page.getAttribute("#mode", "aria-pressed"), "true");
        const progress = await page.evaluate(() => window.progressSeen);
        assert.ok(progress.some((t) => /^Computing plain-GC coordinates… \d+ %$/.test(t)), JSON.stringify(progress.slice(0, 3)));
        assert.equal(await page.isHidden("#progress-line"), true, "the progress line goes when done");
        const gc = await positions(page);
        const outside = movedVertices(rest, gc).filter((v) => !pad.has(v));
        assert.ok(outside.length > 100, `plain GC moves ${outside.length} vertices outside the pad`);
        assert.deepEqual(await page.evaluate(() => window.fatpad.getPose()), poseFatPad, "the same pose");
        await page.selectOption("#view", "heat");
        await shot(page, `editor-${slug}-gc-heat`);
        await page.selectOption("#view", "skin");
        await shot(page, `editor-${slug}-gc`);
        await page.click("#mode");
        await page.waitForFunction(() => window.fatpad.stats().mode === "fatpad");
        assert.deepEqual(await positions(page), fatpad, "the same pose under Fat Pad again, exactly");
        // Under plain GC too, a dragged handle's skin point follows the finger (its own solve).
        await page.click("#mode");
        await page.waitForFunction(() => window.fatpad.stats().mode === "gc");
        const c0 = await handle(page, "chin.center");
        await touchDrag(page, cdp, [{ x: c0.x, y: c0.y, dx: 5, dy: 14 }], { hold: true });
        const c1 = await handle(page, "chin.center");
        const gcMiss = Math.hypot(c1.x - c0.x - 5, c1.y - c0.y - 14);
        assert.ok(gcMiss < FOLLOW_PX, `plain GC: skin point ${gcMiss.toFixed(2)} px from the finger`);
        await release(cdp);
        await page.keyboard.press("Control+z");
        await page.click("#mode");
        await page.waitForFunction(() => window.fatpad.stats().mode === "fatpad");
        assert.deepEqual(await positions(page), fatpad, "undo of the GC drag gives the Fat Pad pose back");

        // Export the posed mesh: OBJ with the posed vertices, a glb the Khronos validator accepts.
        await page.click("#file-toggle");
        const [obj] = await Promise.all([page.waitForEvent("download"), page.click("#export-obj")]);
        assert.equal(obj.suggestedFilename(), "posed-face.obj");
        const v = readFileSync(await obj.path(), "utf8").split("\n").filter((l) => l.startsWith("v "));
        assert.equal(v.length, fatpad.length / 3);
        const worst = Math.max(...v.map((l, i) => Math.max(...l.split(" ").slice(1).map((c, k) => Math.abs(Number(c) - fatpad[3 * i + k])))));
        assert.ok(worst < 1e-6, `OBJ vertices within ${worst} of the posed face`);
        await page.click("#file-toggle");
        const [glbFile] = await Promise.all([page.waitForEvent("download"), page.click("#export-glb")]);
        assert.equal(glbFile.suggestedFilename(), "posed-face.glb");
        const glbBytes = readFileSync(await glbFile.path());
        const report = await validator.validateBytes(new Uint8Array(glbBytes));
        assert.equal(report.issues.numErrors + report.issues.numWarnings, 0, JSON.stringify(report.issues.messages.slice(0, 5)));
        // …and its positions are the posed face's, exactly (f32, render vertices in file order).
        assert.deepEqual(Array.from(glbPositions(glbBytes)), fatpad, "the .glb holds the pose on screen");

        // Session figures in the page: time, moves, undos, deform and frame ms.
        await page.waitForFunction(() => /\d+:\d\d · 2 moves · 1 undo · deform \d+\.\d+ ms · frame \d+\.\d+ ms/.test(document.getElementById("figures").textContent));

        // Plain GC that cannot deform a pose (coordinates that overflow) says so and draws Fat
        // Pad, never Fat Pad silently under the Plain GC button.
        await page.click("#mode");
        await page.waitForFunction(() => window.fatpad.stats().mode === "gc");
        await page.evaluate(() => window.fatpad.damageGcForTests());
        await page.evaluate(() => window.fatpad.setPose({ handles: { "chin.center": [0, 0.002, 0] } }));
        await page.waitForSelector("#error:not([hidden])");
        assert.match(await page.textContent("#error"), /^Plain GC could not deform this pose \(.*\); back to Fat Pad cages\.$/);
        assert.equal(await page.evaluate(() => window.fatpad.mode()), "fatpad");
        assert.equal(await page.getAttribute("#mode", "aria-pressed"), "false");
        await page.evaluate(() => window.fatpad.undo());
        assert.deepEqual(await positions(page), fatpad);
        await page.click("#error");

        // No resource fails to load in these tests (every file they open is served), so no
        // "Failed to load resource" is expected either: any console error or warning fails.
        assert.deepEqual(messages, [], "console errors or warnings");
      } finally {
        await context.close();
      }
    });
  });
}

test("reference panel: choosing an expression shows its distance, auto-pose lowers it in one undo step", async () => {
  const { context, page, messages } = await open(GL_FLAGS);
  try {
    await page.goto(`${server.url}?backend=webgl2`);
    await page.evaluate(() => window.fatpad.ready);
    await page.click("#reference-toggle");
    assert.equal(await page.isVisible("#reference-panel"), true);
    const ids = await page.$$eval("#reference option", (os) => os.map((o) => o.value));
    assert.ok(ids.length >= 1 + 4 + 52, `${ids.length} references on offer`);
    await page.selectOption("#reference", "au12");
    await page.waitForFunction(() => document.getElementById("reference-rms").dataset.rms !== "");
    const rms0 = Number(await page.getAttribute("#reference-rms", "data-rms"));
    assert.ok(rms0 > 2e-4, `the rest face is ${rms0} m from a smile`);
    assert.match(await page.textContent("#reference-rms"), /RMS \d+\.\d{3} mm/);
    assert.equal(await page.isHidden("#error"), true, await page.textContent("#error"));
    // The ghost stands beside the face, framed with it: teal pixels left of the face.
    const ghost = await shot(page, "editor-reference-ghost");
    const face = (await page.evaluate(() => window.fatpad.handles())).filter((h) => h.visible);
    const left = Math.min(...face.map((h) => h.x));
    let teal = 0;
    for (let y = 0; y < ghost.height; y += 3) {
      for (let x = 0; x < left - 20; x += 3) {
        const [r, g, b] = pixel(ghost, x, y);
        if (g > r + 30 && b > r + 10) teal++;
      }
    }
    assert.ok(teal > 300, `${teal} teal ghost pixels beside the face`);
    await page.selectOption("#view", "distance");
    await shot(page, "editor-reference-distance");
    await page.click("#auto-pose");
    await page.waitForFunction((r0) => {
      const rms = Number(document.getElementById("reference-rms").dataset.rms);
      return rms > 0 && rms < r0 * 0.9 && document.getElementById("auto-progress").hidden;
    }, rms0, { timeout: 120_000 });
    const rms1 = Number(await page.getAttribute("#reference-rms", "data-rms"));
    console.log(`# auto-pose to AU-12 (Fat Pad): RMS Hausdorff ${(rms0 * 1000).toFixed(3)} → ${(rms1 * 1000).toFixed(3)} mm`);
    const pose = await page.evaluate(() => window.fatpad.getPose());
    assert.ok(Object.keys(pose.handles).length > 2, "the fit moved handles");
    await shot(page, "editor-reference-fitted");
    await page.selectOption("#view", "skin");
    await page.click("#ghost");
    await shot(page, "editor-reference-fitted-skin");
    // One undo step: back to the rest pose, and the distance back up.
    await page.click("#undo");
    await page.waitForFunction((r0) => Math.abs(Number(document.getElementById("reference-rms").dataset.rms) - r0) < 1e-9, rms0);
    // A mesh of the face's topology as the reference: a pose exported as .obj, loaded back
    // after a reset. Auto-pose then finds that pose again (nearly: the fit is regularised).
    await page.evaluate(() => window.fatpad.setPose({ handles: { "brow.L.outer": [0, 0.006, 0.002], "chin.center": [0, -0.004, 0.003] } }));
    const objBytes = await page.evaluate(() => Array.from(window.fatpad.exportMesh("obj")));
    await page.click("#reset");
    await page.setInputFiles("#reference-file", { name: "my pose.obj", mimeType: "model/obj", buffer: Buffer.from(objBytes) });
    await page.waitForFunction(() => document.getElementById("reference").value === "file:my pose.obj" && document.getElementById("reference-rms").dataset.rms !== "");
    const rmsFile0 = Number(await page.getAttribute("#reference-rms", "data-rms"));
    assert.ok(rmsFile0 > 5e-5, `the rest face is ${rmsFile0} m from the loaded pose`);
    await page.click("#auto-pose");
    await page.waitForFunction((r0) => {
      const rms = Number(document.getElementById("reference-rms").dataset.rms);
      return rms < r0 * 0.5 && document.getElementById("auto-progress").hidden;
    }, rmsFile0, { timeout: 120_000 });
    console.log(`# auto-pose to a loaded .obj of a pose: RMS ${(rmsFile0 * 1000).toFixed(3)} → ${(Number(await page.getAttribute("#reference-rms", "data-rms")) * 1000).toFixed(3)} mm`);
    await page.selectOption("#reference", "au12");
    await page.waitForFunction(() => document.getElementById("reference-rms").dataset.rms !== "");
    // A mesh of another topology is refused with a message; the reference stays.
    await page.setInputFiles("#reference-file", { name: "small.obj", mimeType: "model/obj", buffer: Buffer.from("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n") });
    await page.waitForSelector("#error:not([hidden])");
    assert.match(await page.textContent("#error"), /small\.obj.*3 vertices/);
    assert.equal(await page.inputValue("#reference"), "au12");
    // No reference: the distance map is not on offer.
    await page.selectOption("#reference", "");
    assert.equal(await page.isDisabled('#view option[value="distance"]'), true);
    assert.deepEqual(messages, []);
  } finally {
    await context.close();
  }
});

test("Replay shows the scripted person's drags towards the reference, farthest handle first, as one undo step", async () => {
  const { context, page, messages } = await open(GL_FLAGS);
  try {
    await page.goto(`${server.url}?backend=webgl2`);
    await page.evaluate(() => window.fatpad.ready);
    await page.click("#reference-toggle");
    assert.equal(await page.isDisabled("#replay"), true, "no reference, no replay");
    // A pose of the user's own first: the replay starts from rest, and its undo comes back here.
    const mine = { handles: { "brow.L.outer": [0, 0.004, 0] } };
    await page.evaluate((p) => window.fatpad.setPose(p), mine);
    for (const id of ["au2", "au12", "sadness", "disgust"]) {
      await page.selectOption("#reference", id);
      await page.waitForFunction(() => document.getElementById("reference-rms").dataset.rms !== "");
      assert.equal(await page.isDisabled("#replay"), false);
      // Every marker lit during the replay, in order (a MutationObserver sees each change,
      // however short: a loaded machine may draw a fast drag in one frame).
      const { study, shown, distance, lit } = await page.evaluate(async () => {
        const lit = [];
        const observer = new MutationObserver((records) => {
          for (const r of records) {
            if (!/\breplayed\b/.test(r.oldValue ?? "") && r.target.classList.contains("replayed")) lit.push(r.target.dataset.name);
          }
        });
        observer.observe(document.getElementById("handles"), { subtree: true, attributeFilter: ["class"], attributeOldValue: true });
        const out = await window.fatpad.replay({ dragMs: 120 });
        observer.disconnect();
        return { ...out, lit };
      });
      assert.equal(shown, study.drags.length);
      // The markers lit are the handles of the kept drags, one after the other.
      assert.deepEqual(lit, study.drags.filter((d) => d.kept).map((d) => d.handle));
      const kept = study.drags.filter((d) => d.kept).length;
      assert.ok(kept >= 2, `${kept} of ${study.drags.length} drags kept on ${id}`);
      // The first grab is the handle farthest from its place; the curve never rises.
      for (let k = 1; k < study.drags.length; k++) assert.ok(study.drags[k].rms <= study.drags[k - 1].rms + 1e-12);
      // The face shows the study's final pose, and the page measures the study's own figure.
      assert.deepEqual(await page.evaluate(() => window.fatpad.getPose()), JSON.parse(study.pose));
      assert.ok(Math.abs(distance[0] - study.rms) < 1e-9, `page ${distance[0]} m, study ${study.rms} m`);
      assert.ok(study.rms < study.rest, `${id}: ${study.rest} → ${study.rms} m`);
      console.log(`# replay ${id} (Fat Pad, 10 drags, ${kept} kept): RMS ${(study.rest * 1000).toFixed(3)} → ${(study.rms * 1000).toFixed(3)} mm`);
      assert.equal(await page.locator("#handles .handle.replayed").count(), 0);
      await shot(page, `editor-replay-${id}`);
      // One undo step: back to the user's own pose.
      await page.click("#undo");
      await page.waitForFunction((p) => JSON.stringify(window.fatpad.getPose()) === JSON.stringify(p), mine);
    }
    // Slow drags: the dragged handle's marker is lit and the line names it. Stop in the
    // middle: the pose shown stays, still one undo step.
    await page.selectOption("#reference", "au12");
    await page.waitForFunction(() => document.getElementById("reference-rms").dataset.rms !== "");
    const running = page.evaluate(() => window.fatpad.replay({ dragMs: 4000 }));
    await page.waitForSelector("#handles .handle.replayed", { timeout: 60_000 });
    assert.match(await page.textContent("#progress-line"), /^Drag \d+ of 10: \S+ · RMS \d+\.\d{3} mm$/);
    await shot(page, "editor-replay-running");
    await page.click("#replay");
    const { shown } = await running;
    assert.ok(shown < 10, `stopped after ${shown} drags`);
    assert.notDeepEqual(await page.evaluate(() => window.fatpad.getPose()), mine);
    await page.click("#undo");
    await page.waitForFunction((p) => JSON.stringify(window.fatpad.getPose()) === JSON.stringify(p), mine);
    assert.equal(await page.isHidden("#error"), true, await page.textContent("#error"));
    assert.deepEqual(messages, []);
  } finally {
    await context.close();
  }
});

test("a panic in the wasm shows a message and the autosaved pose survives it", async () => {
  const { context, page, messages } = await open(GL_FLAGS);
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
  const { context, page, messages } = await open(GL_FLAGS, { width: 390, height: 844 });
  try {
    await page.goto(`${server.url}?backend=webgl2`);
    await page.evaluate(() => window.fatpad.ready);
    const boxes = await page.$$eval("#toolbar > button, #toolbar > select", (bs) => bs.map((b) => b.getBoundingClientRect().toJSON()));
    for (const b of boxes) assert.ok(b.width >= 44 && b.height >= 44, JSON.stringify(b));
    assert.ok(Math.max(...boxes.map((b) => b.bottom)) < 844 * 0.25, "controls stay in the top quarter");
    await shot(page, "editor-phone");
    // The reference strip fits the width, above the status line, with touch-sized controls.
    await page.click("#reference-toggle");
    await page.selectOption("#reference", "sadness");
    await page.waitForFunction(() => document.getElementById("reference-rms").dataset.rms !== "");
    const strip = await page.$$eval("#reference-panel button, #reference-panel select", (bs) => bs.map((b) => b.getBoundingClientRect().toJSON()));
    for (const b of strip.filter((b) => b.width > 0)) {
      assert.ok(b.height >= 44 && b.left >= 0 && b.right <= 390 && b.bottom < 844 - 40, JSON.stringify(b));
    }
    await shot(page, "editor-phone-reference");
    assert.deepEqual(messages, []);
  } finally {
    await context.close();
  }
});
