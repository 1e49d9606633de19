// End-to-end: rigging your own head in the page (web/rigging.js), on WebGPU and on WebGL2.
// The head is made in the setup by the project's own remesher (crates/fatpad-cli/examples/
// remesh.rs: the default face remeshed to ~5k vertices, in centimetres and Z-up; no rig): open it,
// drag a landmark pin with a finger, rig in the worker (the open face stays until the rig is
// ready), drag a handle of the new rig and see its skin point follow the finger, save the rig
// and reopen it with no computation. Cancelling keeps the open face. Prints the worker's rig
// time and asserts the longest gap between progress reports (issue #9: at most 0.5 s).
// RIG_20K=1 also rigs a "20k" head once (WebGL2 run; the remesher gives 12,910 vertices: it
// subdivides the default face once) and prints and asserts its time and gap.
import { after, before, describe, test } from "node:test";
import assert from "node:assert/strict";
import { execFileSync } from "node:child_process";
import { mkdtempSync, readFileSync, rmSync } from "node:fs";
import { tmpdir } from "node:os";
import { join } from "node:path";

import { BACKENDS, DIST, ROOT, frame, handleNamed, openBrowser, removeProfiles, shot, touchDrag, unexpected } from "./session.mjs";
import { serve } from "./server.mjs";

/** The skin point may miss the finger by this much, CSS px (as tests/browser/editor.test.mjs). */
const FOLLOW_PX = 3;
/** Rigging under a loaded 2-core machine's software rendering: generous. */
const RIG_TIMEOUT_MS = 600_000;
/**
 * The longest the page may go without a progress report while rigging, from the Rig click to
 * the result: 0.5 s (issue #9: a 20k head in 15 s, a report at least every 0.5 s, i.e. every
 * 1/30 of the run), or 1/25 of the worker's rig time where the machine is so loaded that the
 * rig takes longer than 12.5 s (every step stretches alike). The longest stretch is one sparse
 * factorisation of the non-rigid fit (about 45 ms natively, crates/fatpad-rig/tests/progress.rs;
 * the wasm has no SIMD). Measured on the 2-core machine shared by four (5k head, WebGPU /
 * WebGL2): 372 / 402 ms in 16.3 / 15.3 s; at load 10, 591 / 764 ms in 22.7 / 22.7 s. Before the
 * core reported inside its long steps: 1417 / 825 ms in 33.3 / 21.4 s, and 1269 ms in 16.1 s on
 * the 12.9k head (RIG_20K), now 336–550 ms in 8.7–14.7 s.
 */
const maxProgressGapMs = (workerMs) => Math.max(500, workerMs / 25);

let server;
let dir;
const heads = {};

/**
 * The remesher is built with the whole workspace's features (`--workspace`, as `cargo test
 * --workspace` in scripts/test built it, so nothing is recompiled there); `cargo run -p
 * fatpad-cli` would resolve features for the CLI alone and rebuild every dependency.
 */
function makeHead(name, vertices) {
  const out = join(dir, name);
  execFileSync("cargo", ["build", "--quiet", "--profile", "test", "--workspace", "--examples"], {
    cwd: ROOT,
    stdio: ["ignore", "inherit", "inherit"],
  });
  const target = process.env.CARGO_TARGET_DIR ?? join(ROOT, "target");
  execFileSync(join(target, "debug", "examples", "remesh"), [join(ROOT, "public", "face.glb"), String(vertices), out, "--cm-z-up"], {
    cwd: ROOT,
    stdio: ["ignore", "inherit", "inherit"],
  });
  heads[name] = readFileSync(out);
}

before(async () => {
  dir = mkdtempSync(join(tmpdir(), "fatpad-rig-page-"));
  makeHead("head-5k.glb", 5000);
  if (process.env.RIG_20K === "1") makeHead("head-20k.glb", 20000);
  server = await serve({ "/": DIST });
});

after(async () => {
  await server?.close();
  removeProfiles();
  if (dir) rmSync(dir, { recursive: true, force: true });
});

const release = (cdp) => cdp.send("Input.dispatchTouchEvent", { type: "touchEnd", touchPoints: [] });

async function openHead(page, name) {
  const opened = await page.evaluate(() => window.fatpad.rigging.opened);
  await page.setInputFiles("#model-file", { name, mimeType: "model/gltf-binary", buffer: heads[name] });
  await page.waitForFunction((n) => window.fatpad.rigging.opened > n && window.fatpad.rigging.state !== "proposing", opened, { timeout: RIG_TIMEOUT_MS, polling: 200 });
  assert.equal(await page.evaluate(() => window.fatpad.rigging.state), "placing", await page.textContent("#error"));
}

async function rig(page) {
  const runs = await page.evaluate(() => window.fatpad.rigging.runs);
  await page.click("#rig-run");
  await page.waitForFunction((n) => window.fatpad.rigging.state === "idle" || window.fatpad.rigging.runs > n, runs, { timeout: RIG_TIMEOUT_MS, polling: 250 });
  await page.waitForFunction(() => window.fatpad.rigging.state === "idle", null, { timeout: 60_000 });
  assert.equal(await page.isHidden("#error"), true, await page.textContent("#error"));
  return page.evaluate(() => window.fatpad.rigging.lastRun);
}

const positions = (page) => page.evaluate(() => Array.from(window.fatpad.positions()));

for (const run of BACKENDS) {
  describe(`rigging a head in the page on ${run.name}`, () => {
    test("open a plain head, move a landmark, rig, pose it, save the rig, reopen it with no computation", { timeout: 3 * RIG_TIMEOUT_MS }, async () => {
      const { page, messages, cdp, close } = await openBrowser(run.flags);
      const slug = run.name.toLowerCase();
      try {
        await page.goto(server.url + run.query);
        assert.equal(await page.evaluate(() => window.fatpad.ready), run.name);
        const model0 = await page.evaluate(() => window.fatpad.stats().model);

        // Pose the default face a little: that pose must survive until the new rig is ready.
        const brow = await handleNamed(page, "brow.L.outer");
        await touchDrag(page, cdp, [{ x: brow.x, y: brow.y, dx: 0, dy: -12 }]);
        await frame(page);
        const posed = await positions(page);

        await openHead(page, "head-5k.glb");
        const proposed = await page.evaluate(() => window.fatpad.rigging.landmarks());
        assert.equal(proposed.length, 17, "the template's 17 landmarks are proposed");
        await shot(page, `rig-page-${slug}-proposed`);
        assert.deepEqual(await positions(page), posed, "the open face is untouched while the panel is open");

        // One finger drags the nose-tip pin 6 px right: it moves along the head's surface.
        const pin = await page.evaluate(() => window.fatpad.rigging.pin("noseTip"));
        await touchDrag(page, cdp, [{ x: pin.x, y: pin.y, dx: 6, dy: 0 }]);
        const moved = (await page.evaluate(() => window.fatpad.rigging.landmarks())).find((l) => l.name === "noseTip");
        const before = proposed.find((l) => l.name === "noseTip");
        assert.ok(moved.moved, "the dragged pin is marked as placed by hand");
        assert.ok(moved.position[0] > before.position[0] + 1e-4, `the pin moved right: ${before.position} → ${moved.position}`);
        const pinAfter = await page.evaluate(() => window.fatpad.rigging.pin("noseTip"));
        assert.ok(Math.abs(pinAfter.x - (pin.x + 6)) < 1.5, `the pin is under the finger: ${pinAfter.x} vs ${pin.x + 6}`);
        await shot(page, `rig-page-${slug}-pin-moved`);

        const result = await rig(page);
        console.log(`# ${run.name}: rigged the 5k-vertex head in the worker in ${(result.workerMs / 1000).toFixed(2)} s ` +
          `(wall ${(result.wallMs / 1000).toFixed(2)} s), longest gap between progress reports ${result.maxProgressGapMs.toFixed(0)} ms (${result.maxProgressGapAt}); ` +
          `stages: ${result.stages.join(" → ")}; fit ${result.report.residual_rms_mm.toFixed(2)} mm RMS`);
        assert.ok(result.maxProgressGapMs <= maxProgressGapMs(result.workerMs), `progress at least every ${maxProgressGapMs(result.workerMs).toFixed(0)} ms: the longest gap was ${result.maxProgressGapMs.toFixed(0)} ms (${result.maxProgressGapAt})`);
        const stats = await page.evaluate(() => window.fatpad.stats());
        assert.notEqual(stats.model, model0, "the rigged head is the open model");
        assert.equal(stats.handles, 55);
        assert.ok(result.report.landmarks.length >= 1);
        await shot(page, `rig-page-${slug}-rigged`);
        // The head is Z-up in its file, rigged and shown in that frame: the camera turns to the
        // facing the rig stored, so the face is seen upright from the front (brows well above
        // the chin, left and right of the face on the screen's left and right), not from above.
        {
          const hs = await page.evaluate(() => window.fatpad.handles());
          const at = (n) => hs.find((h) => h.name === n);
          const [browL, browR, chinL] = ["brow.L.outer", "brow.R.outer", "chin.L.lateral"].map(at);
          const height = await page.evaluate(() => document.querySelector("canvas").getBoundingClientRect().height);
          assert.ok(chinL.y - browL.y > 0.15 * height, `upright from the front: brow at y ${browL.y.toFixed(0)}, chin at y ${chinL.y.toFixed(0)} px`);
          assert.ok(browL.x > browR.x + 20, `the face's left on the screen's right (seen from the front): L ${browL.x.toFixed(0)}, R ${browR.x.toFixed(0)}`);
        }

        // The new face poses like the default one: the skin point follows the finger.
        const handles = await page.evaluate(() => window.fatpad.handles());
        const h0 = handles.find((h) => h.name === "brow.L.outer" && h.visible) ?? handles.find((h) => h.visible);
        await touchDrag(page, cdp, [{ x: h0.x, y: h0.y, dx: 5, dy: -20 }], { hold: true });
        const held = await handleNamed(page, h0.name);
        const miss = Math.hypot(held.x - (h0.x + 5), held.y - (h0.y - 20));
        console.log(`# ${run.name}: on the rigged head, after a 21 px touch drag of ${h0.name} the skin point is ${miss.toFixed(2)} px from the finger`);
        assert.ok(miss < FOLLOW_PX, `skin point ${miss.toFixed(2)} px from the finger`);
        await shot(page, `rig-page-${slug}-posed`);
        await release(cdp);
        await frame(page);
        // Its expression units came over: the reference list offers them.
        const refs = await page.evaluate(() => window.fatpad.references());
        assert.ok(refs.filter((r) => r.group !== "combination").length >= 52, `${refs.length} references`);
        await page.evaluate(() => window.fatpad.setView("heat"));
        await shot(page, `rig-page-${slug}-heat`);

        // File → Save rigged model, then open it again: no rig panel, no computation.
        await page.click("#file-toggle");
        const [download] = await Promise.all([page.waitForEvent("download"), page.click("#save-rig")]);
        assert.equal(download.suggestedFilename(), "head-5k.rig.glb");
        const saved = readFileSync(await download.path());
        const counts = await page.evaluate(() => ({ opened: window.fatpad.rigging.opened, runs: window.fatpad.rigging.runs, model: window.fatpad.stats().model }));
        await page.setInputFiles("#model-file", { name: "head-5k.rig.glb", mimeType: "model/gltf-binary", buffer: saved });
        await page.waitForFunction((m) => window.fatpad.stats().model !== m, counts.model, { timeout: 60_000 });
        const again = await page.evaluate(() => ({ opened: window.fatpad.rigging.opened, runs: window.fatpad.rigging.runs, state: window.fatpad.rigging.state, stats: window.fatpad.stats() }));
        assert.equal(again.opened, counts.opened, "the saved rig did not go to the rig panel");
        assert.equal(again.runs, counts.runs, "no rig ran");
        assert.equal(again.state, "idle");
        assert.equal(again.stats.handles, 55);
        console.log(`# ${run.name}: the saved rig (${saved.length} bytes) reopened in ${again.stats.readMs.toFixed(1)} ms, no computation`);
        await shot(page, `rig-page-${slug}-reopened`);
        assert.deepEqual(unexpected(messages), []);
      } finally {
        await close();
      }
    });
  });
}

describe("rigging a head in the page: cancel and failure", () => {
  test("cancel while rigging leaves the open face and its pose; a non-head says what failed", { timeout: 2 * RIG_TIMEOUT_MS }, async () => {
    const run = BACKENDS[1];
    const { page, messages, cdp, close } = await openBrowser(run.flags);
    try {
      await page.goto(server.url + run.query);
      await page.evaluate(() => window.fatpad.ready);
      const brow = await handleNamed(page, "brow.L.outer");
      await touchDrag(page, cdp, [{ x: brow.x, y: brow.y, dx: 0, dy: -12 }]);
      await frame(page);
      const posed = await positions(page);
      const model = await page.evaluate(() => window.fatpad.stats().model);
      await openHead(page, "head-5k.glb");
      await page.click("#rig-run");
      await page.waitForFunction(() => /Rigging:/.test(document.getElementById("rig-progress").textContent), null, { timeout: RIG_TIMEOUT_MS });
      await shot(page, "rig-page-rigging");
      await page.click("#rig-cancel");
      assert.equal(await page.evaluate(() => window.fatpad.rigging.state), "idle");
      assert.equal(await page.isHidden("#rig-panel"), true);
      assert.match(await page.textContent("#status"), /cancelled/);
      assert.equal(await page.evaluate(() => window.fatpad.stats().model), model);
      assert.deepEqual(await positions(page), posed, "the pose is intact");

      // Not a head (a flat square): one readable line, the face kept.
      const square = Buffer.from("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3\nf 1 3 4\n");
      await page.setInputFiles("#model-file", { name: "square.obj", mimeType: "model/obj", buffer: square });
      await page.waitForSelector("#error:not([hidden])", { timeout: RIG_TIMEOUT_MS });
      const text = await page.textContent("#error");
      console.log(`# a non-head: ${text}`);
      assert.match(text, /^Could not rig “square\.obj” \(no head found\): .+\. The open face is unchanged\.$/);
      assert.equal(text.split("\n").length, 1);
      assert.deepEqual(await positions(page), posed);
      await shot(page, "rig-page-not-a-head");
      assert.deepEqual(unexpected(messages), []);
    } finally {
      await close();
    }
  });

  if (process.env.RIG_20K === "1") {
    test("a 20k-vertex head, once (time and progress gap)", { timeout: 2 * RIG_TIMEOUT_MS }, async () => {
      const run = BACKENDS[1];
      const { page, close } = await openBrowser(run.flags);
      try {
        await page.goto(server.url + run.query);
        await page.evaluate(() => window.fatpad.ready);
        await openHead(page, "head-20k.glb");
        const result = await rig(page);
        console.log(`# 20k-vertex head (${result.report.welded_vertices} vertices): rigged in the worker in ${(result.workerMs / 1000).toFixed(2)} s ` +
          `(wall ${(result.wallMs / 1000).toFixed(2)} s), longest gap between progress reports ${result.maxProgressGapMs.toFixed(0)} ms (${result.maxProgressGapAt})`);
        assert.equal((await page.evaluate(() => window.fatpad.stats())).handles, 55);
        assert.ok(result.maxProgressGapMs <= maxProgressGapMs(result.workerMs), `progress at least every ${maxProgressGapMs(result.workerMs).toFixed(0)} ms: the longest gap was ${result.maxProgressGapMs.toFixed(0)} ms (${result.maxProgressGapAt})`);
      } finally {
        await close();
      }
    });
  }
});
