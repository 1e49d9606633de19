// End-to-end: rigging your own head in the page (web/rigging.js), on WebGPU and on WebGL2.
// The heads are made in the setup by the project's own remesher (crates/fatpad-cli/examples/
// remesh.rs; no rig). On both backends: a head with more than its face (`--with-props`: the
// default face remeshed to ~3k vertices, its data in centimetres and Z-up on a node that scales,
// turns and moves it, and the default face's eyeballs, teeth, tongue and mouth as six meshes of
// their own at the scene's root): the panel proposes the face mesh and lists the others; picking
// the teeth fails in one line, the face's proposal and the open face kept (on WebGL2 also an
// eyeball, which fails at Rig); back on the face, drag a landmark pin with a finger, rig in the
// worker (the open face stays until the rig is ready), see the six other meshes drawn where the
// file puts them relative to the face, drag a handle of the new rig and see its skin point
// follow the finger, save the rig (its other meshes, nodes and their data as they were) and
// reopen it with no computation. Then a one-mesh head (~5k vertices, centimetres, Z-up): no
// mesh choice; cancelling keeps the open face. A ~3k head through `gltf-transform meshopt` (the
// real client, as heads ship on the web) opens, rigs with 61 handles and poses (WebGPU); the
// default rig through `gltf-transform dedup` (its rig stale) opens the rig panel, which says so,
// and rigs again. Prints the worker's rig time and asserts the
// longest gap between progress reports (issue #9: at most 0.5 s; on a loaded machine the worker's
// time / 25, the 15 s with a report every 0.5 s).
// RIG_20K=1 also rigs a 20k-vertex head once (WebGL2 run) and prints and asserts its time and gap.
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
function makeHead(name, vertices, flag = "--cm-z-up") {
  const out = join(dir, name);
  execFileSync("cargo", ["build", "--quiet", "--profile", "test", "--workspace", "--examples"], {
    cwd: ROOT,
    stdio: ["ignore", "inherit", "inherit"],
  });
  const target = process.env.CARGO_TARGET_DIR ?? join(ROOT, "target");
  execFileSync(join(target, "debug", "examples", "remesh"), [join(ROOT, "public", "face.glb"), String(vertices), out, flag], {
    cwd: ROOT,
    stdio: ["ignore", "inherit", "inherit"],
  });
  heads[name] = readFileSync(out);
}

before(async () => {
  dir = mkdtempSync(join(tmpdir(), "fatpad-rig-page-"));
  makeHead("head-5k.glb", 5000);
  makeHead("head-props.glb", 3000, "--with-props");
  if (process.env.RIG_20K === "1") makeHead("head-20k.glb", 20000);
  // The 3k head as the web often ships heads: `gltf-transform meshopt` (npm @gltf-transform/cli,
  // the real client): quantised attributes on meshopt streams, octahedral normals.
  makeHead("head-3k.glb", 3000);
  execFileSync(process.execPath, [join(ROOT, "node_modules", "@gltf-transform", "cli", "bin", "cli.js"), "meshopt", join(dir, "head-3k.glb"), join(dir, "head-3k-meshopt.glb")], {
    cwd: ROOT,
    stdio: ["ignore", "ignore", "inherit"],
  });
  heads["head-3k-meshopt.glb"] = readFileSync(join(dir, "head-3k-meshopt.glb"));
  // The default rig through `gltf-transform dedup`, which renumbers the accessors its extras name.
  execFileSync(process.execPath, [join(ROOT, "node_modules", "@gltf-transform", "cli", "bin", "cli.js"), "dedup", join(ROOT, "public", "rig.glb"), join(dir, "rig-dedup.glb")], {
    cwd: ROOT,
    stdio: ["ignore", "ignore", "inherit"],
  });
  heads["rig-dedup.glb"] = readFileSync(join(dir, "rig-dedup.glb"));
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

/** A .glb's JSON and binary chunk. */
function readGlb(bytes) {
  const jsonLength = bytes.readUInt32LE(12);
  const json = JSON.parse(bytes.subarray(20, 20 + jsonLength).toString("utf8"));
  const binStart = 20 + jsonLength;
  const bin = binStart < bytes.length ? bytes.subarray(binStart + 8, binStart + 8 + bytes.readUInt32LE(binStart)) : Buffer.alloc(0);
  return { json, bin };
}

/** The bytes of accessor `i` of a .glb (tightly packed: the writers here use no byteStride). */
function accessorBytes({ json, bin }, i) {
  const a = json.accessors[i];
  const v = json.bufferViews[a.bufferView];
  const size = { 5126: 4, 5125: 4, 5123: 2, 5121: 1 }[a.componentType] * { SCALAR: 1, VEC2: 2, VEC3: 3, VEC4: 4 }[a.type];
  const start = (v.byteOffset ?? 0) + (a.byteOffset ?? 0);
  return bin.subarray(start, start + a.count * size);
}

/** A point of the scene into node `node`'s frame (its translation, rotation, scale undone; a node at
 * the scene's root with no matrix, as the test head's face node is). */
function intoNode(node, [x, y, z]) {
  const [tx, ty, tz] = node.translation ?? [0, 0, 0];
  const [qx, qy, qz, qw] = node.rotation ?? [0, 0, 0, 1];
  const [sx, sy, sz] = node.scale ?? [1, 1, 1];
  const v = [x - tx, y - ty, z - tz];
  // Rotate by the conjugate quaternion: v + 2w(u × v) + 2u × (u × v), u = −q.xyz.
  const u = [-qx, -qy, -qz];
  const cross = (a, b) => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
  const c = cross(u, v);
  const cc = cross(u, c);
  const r = [0, 1, 2].map((k) => v[k] + 2 * qw * c[k] + 2 * cc[k]);
  return [r[0] / sx, r[1] / sy, r[2] / sz];
}

/** The box of accessor `i`'s VEC3 floats, mapped by `f`. */
function boxOf(glb, i, f = (p) => p) {
  const b = accessorBytes(glb, i);
  const box = [Infinity, Infinity, Infinity, -Infinity, -Infinity, -Infinity];
  for (let o = 0; o < b.length; o += 12) {
    const p = f([b.readFloatLE(o), b.readFloatLE(o + 4), b.readFloatLE(o + 8)]);
    for (let k = 0; k < 3; k++) {
      box[k] = Math.min(box[k], p[k]);
      box[k + 3] = Math.max(box[k + 3], p[k]);
    }
  }
  return box;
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

        // A file with seven meshes: the face (the most triangles) is proposed, every mesh listed.
        const input = readGlb(heads["head-props.glb"]);
        const names = input.json.meshes.map((m) => m.name);
        await openHead(page, "head-props.glb");
        assert.equal(await page.isVisible("#rig-mesh"), true, "several meshes: the panel offers a choice");
        const choice = await page.evaluate(() => ({ meshes: window.fatpad.rigging.meshes(), mesh: window.fatpad.rigging.mesh }));
        assert.deepEqual(choice.meshes.map((m) => m.name), names, "every mesh of the file is listed, in file order");
        const largest = choice.meshes.reduce((a, b) => (b.triangles > a.triangles ? b : a));
        assert.equal(largest.name, "face");
        assert.equal(choice.mesh, largest.index, "the mesh with the most triangles is proposed");
        assert.equal(await page.$eval("#rig-mesh", (el) => el.value), String(largest.index));
        const selectedText = await page.$eval("#rig-mesh", (el) => el.selectedOptions[0].textContent);
        assert.match(selectedText, new RegExp(`^face · ${largest.triangles.toLocaleString("en")} triangles$`));
        const box = await page.locator("#rig-mesh").boundingBox();
        assert.ok(box.height >= 44, `the select is a touch target: ${box.height} px high`);
        const proposed = await page.evaluate(() => window.fatpad.rigging.landmarks());
        assert.equal(proposed.length, 17, "the template's 17 landmarks are proposed");
        await shot(page, `rig-page-${slug}-proposed`);
        assert.deepEqual(await positions(page), posed, "the open face is untouched while the panel is open");

        // Pick the upper teeth: no face is found there, the panel says so in one line and keeps
        // the face's proposal; the open face and its pose are untouched.
        const mark = performance.now();
        const teeth = choice.meshes.find((m) => m.name === "teeth.upper");
        await page.selectOption("#rig-mesh", String(teeth.index));
        await page.waitForSelector("#rig-error:not([hidden])", { timeout: RIG_TIMEOUT_MS });
        const teethError = await page.textContent("#rig-error");
        console.log(`# ${run.name}: picking the teeth (${(performance.now() - mark).toFixed(0)} ms): ${teethError}`);
        assert.match(teethError, /^Could not rig mesh “teeth\.upper” of “head-props\.glb” \(no head found\): [^\n]+\. The open face is unchanged; the panel keeps “face”\.$/);
        assert.equal(teethError.split("\n").length, 1, "one line");
        assert.equal(await page.evaluate(() => window.fatpad.rigging.state), "placing");
        assert.equal(await page.evaluate(() => window.fatpad.rigging.mesh), largest.index, "the face is still the mesh to rig");
        assert.equal(await page.$eval("#rig-mesh", (el) => el.value), String(largest.index), "the select shows it again");
        assert.deepEqual(await page.evaluate(() => window.fatpad.rigging.landmarks()), proposed, "with its pins");
        assert.equal(await page.evaluate(() => window.fatpad.stats().model), model0, "the open face stays");
        assert.deepEqual(await positions(page), posed, "its pose too");
        await shot(page, `rig-page-${slug}-teeth-refused`);

        if (run.name === "WebGL2") {
          // Once (it is the worker's, not the backend's): an eyeball has a frame and pins, but
          // rigging it fails (its pads come out empty), in one line inside the panel, the open face
          // kept; going back to the face then answers from the worker's memory.
          const mark = performance.now();
          const eye = choice.meshes.find((m) => m.name === "eye.L");
          await page.selectOption("#rig-mesh", String(eye.index));
          await page.waitForFunction((i) => window.fatpad.rigging.state === "placing" && window.fatpad.rigging.mesh === i, eye.index, { timeout: RIG_TIMEOUT_MS, polling: 200 });
          assert.equal(await page.isHidden("#rig-error"), true, "the error line goes with a new pick");
          await page.click("#rig-run");
          await page.waitForSelector("#rig-error:not([hidden])", { timeout: RIG_TIMEOUT_MS });
          const eyeError = await page.textContent("#rig-error");
          console.log(`# ${run.name}: picking and rigging the eyeball (${(performance.now() - mark).toFixed(0)} ms): ${eyeError}`);
          assert.match(eyeError, /^Could not rig mesh “eye\.L” of “head-props\.glb” \(rigging failed\): [^\n]+\. The open face is unchanged\.$/);
          assert.equal(eyeError.split("\n").length, 1, "one line");
          assert.equal(await page.evaluate(() => window.fatpad.stats().model), model0, "the open face stays");
          assert.deepEqual(await positions(page), posed, "its pose too");
          assert.equal(await page.evaluate(() => window.fatpad.rigging.state), "placing", "the panel stays for another pick");
          await shot(page, `rig-page-${slug}-eyeball-refused`);
          const back = performance.now();
          await page.selectOption("#rig-mesh", String(largest.index));
          await page.waitForFunction((i) => window.fatpad.rigging.state === "placing" && window.fatpad.rigging.mesh === i, largest.index, { timeout: RIG_TIMEOUT_MS, polling: 50 });
          console.log(`# ${run.name}: back to the face in ${(performance.now() - back).toFixed(0)} ms (proposed before)`);
          assert.deepEqual(await page.evaluate(() => window.fatpad.rigging.landmarks()), proposed, "the face's proposal again");
        }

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
        console.log(`# ${run.name}: rigged the 3k-vertex face of the seven-mesh head in the worker in ${(result.workerMs / 1000).toFixed(2)} s ` +
          `(wall ${(result.wallMs / 1000).toFixed(2)} s), longest gap between progress reports ${result.maxProgressGapMs.toFixed(0)} ms (${result.maxProgressGapAt}); ` +
          `stages: ${result.stages.join(" → ")}; fit ${result.report.residual_rms_mm.toFixed(2)} mm RMS`);
        assert.ok(result.maxProgressGapMs <= maxProgressGapMs(result.workerMs), `progress at least every ${maxProgressGapMs(result.workerMs).toFixed(0)} ms: the longest gap was ${result.maxProgressGapMs.toFixed(0)} ms (${result.maxProgressGapAt})`);
        const stats = await page.evaluate(() => window.fatpad.stats());
        assert.notEqual(stats.model, model0, "the rigged head is the open model");
        assert.equal(stats.handles, 61);
        assert.equal(result.report.mesh, "face");
        assert.equal(stats.props, names.length - 1, "the file's other meshes are drawn with the face");
        {
          // Where: in the face's frame (the face node's scale, turn and move undone), as an
          // independent reading of the file places them, and inside the face's own box.
          const drawn = Array.from(await page.evaluate(() => window.fatpad.propBounds()));
          const faceBox = boxOf(input, input.json.meshes[largest.index].primitives[0].attributes.POSITION);
          const faceNode = input.json.nodes.find((n) => n.mesh === largest.index);
          const size = Math.max(...[0, 1, 2].map((k) => faceBox[k + 3] - faceBox[k]));
          let n = 0;
          for (const [i, m] of input.json.meshes.entries()) {
            if (i === largest.index) continue;
            const want = boxOf(input, m.primitives[0].attributes.POSITION, (p) => intoNode(faceNode, p));
            const got = drawn.slice(6 * n, 6 * n + 6);
            n += 1;
            const off = Math.max(...got.map((g, k) => Math.abs(g - want[k])));
            assert.ok(off < 1e-4 * size, `${m.name}: drawn at ${got.map((g) => g.toFixed(2))}, the file puts it at ${want.map((w) => w.toFixed(2))}`);
            for (let k = 0; k < 3; k++) {
              assert.ok(got[k] >= faceBox[k] && got[k + 3] <= faceBox[k + 3], `${m.name} inside the head (axis ${k}): ${got.map((g) => g.toFixed(2))} in ${faceBox.map((g) => g.toFixed(2))}`);
            }
          }
        }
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
        assert.equal(download.suggestedFilename(), "head-props.rig.glb");
        const saved = readFileSync(await download.path());
        {
          // The other meshes are kept as they were: names, nodes (the face's transform too),
          // materials, and their vertex data byte for byte; the rig is on the face mesh.
          const out = readGlb(saved);
          assert.deepEqual(out.json.meshes.map((m) => m.name), names);
          assert.deepEqual(out.json.nodes, input.json.nodes);
          assert.deepEqual(out.json.materials, input.json.materials);
          assert.ok(out.json.meshes[largest.index].extras?.fatpad, "the rig is in the face mesh's extras");
          for (const [i, m] of input.json.meshes.entries()) {
            if (i === largest.index) continue;
            const [a, b] = [m.primitives[0], out.json.meshes[i].primitives[0]];
            assert.deepEqual(Object.keys(b.attributes), Object.keys(a.attributes), `${m.name}: no attribute added`);
            assert.ok(accessorBytes(out, b.attributes.POSITION).equals(accessorBytes(input, a.attributes.POSITION)), `${m.name}: positions kept`);
            assert.ok(accessorBytes(out, b.indices).equals(accessorBytes(input, a.indices)), `${m.name}: triangles kept`);
            assert.equal(b.material, a.material, `${m.name}: material`);
          }
        }
        const counts = await page.evaluate(() => ({ opened: window.fatpad.rigging.opened, runs: window.fatpad.rigging.runs, model: window.fatpad.stats().model }));
        await page.setInputFiles("#model-file", { name: "head-props.rig.glb", mimeType: "model/gltf-binary", buffer: saved });
        await page.waitForFunction((m) => window.fatpad.stats().model !== m, counts.model, { timeout: 60_000 });
        const again = await page.evaluate(() => ({ opened: window.fatpad.rigging.opened, runs: window.fatpad.rigging.runs, state: window.fatpad.rigging.state, stats: window.fatpad.stats() }));
        assert.equal(again.opened, counts.opened, "the saved rig did not go to the rig panel");
        assert.equal(again.runs, counts.runs, "no rig ran");
        assert.equal(again.state, "idle");
        assert.equal(again.stats.handles, 61);
        assert.equal(again.stats.props, names.length - 1, "the other meshes again");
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
      assert.equal(await page.isHidden("#rig-mesh-row"), true, "one mesh: no choice");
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

  test("a meshopt-compressed head (gltf-transform meshopt) opens, rigs and poses; a stale rig is rigged again", { timeout: 2 * RIG_TIMEOUT_MS }, async () => {
    const run = BACKENDS[0];
    const { page, messages, cdp, close } = await openBrowser(run.flags);
    try {
      const { json } = readGlb(heads["head-3k-meshopt.glb"]);
      assert.ok(json.extensionsRequired.includes("EXT_meshopt_compression"), "the file is compressed");
      await page.goto(server.url + run.query);
      await page.evaluate(() => window.fatpad.ready);
      await openHead(page, "head-3k-meshopt.glb");
      const result = await rig(page);
      console.log(`# ${run.name}: a meshopt head (${heads["head-3k-meshopt.glb"].length} bytes) rigged in the worker in ${(result.workerMs / 1000).toFixed(2)} s, fit ${result.report.residual_rms_mm.toFixed(3)} mm RMS`);
      assert.equal((await page.evaluate(() => window.fatpad.stats())).handles, 61);
      assert.equal(result.report.empty_pads.length, 0);
      const handles = await page.evaluate(() => window.fatpad.handles());
      const h0 = handles.find((h) => h.name === "brow.L.outer" && h.visible) ?? handles.find((h) => h.visible);
      await touchDrag(page, cdp, [{ x: h0.x, y: h0.y, dx: 5, dy: -20 }], { hold: true });
      const held = await handleNamed(page, h0.name);
      const miss = Math.hypot(held.x - (h0.x + 5), held.y - (h0.y - 20));
      assert.ok(miss < FOLLOW_PX, `skin point ${miss.toFixed(2)} px from the finger`);
      await shot(page, "rig-page-meshopt-posed");
      await release(cdp);

      // A rig an editor made stale (gltf-transform dedup): the page offers to rig it again.
      await openHead(page, "rig-dedup.glb");
      const line = await page.textContent("#rig-progress");
      assert.match(line, /Its rig no longer fits the file \(an editor renumbered it\), so it is rigged again\./);
      const again = await rig(page);
      assert.equal((await page.evaluate(() => window.fatpad.stats())).handles, 61);
      console.log(`# ${run.name}: a stale rig (gltf-transform dedup) rigged again in ${(again.workerMs / 1000).toFixed(2)} s`);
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
        assert.equal((await page.evaluate(() => window.fatpad.stats())).handles, 61);
        assert.ok(result.maxProgressGapMs <= maxProgressGapMs(result.workerMs), `progress at least every ${maxProgressGapMs(result.workerMs).toFixed(0)} ms: the longest gap was ${result.maxProgressGapMs.toFixed(0)} ms (${result.maxProgressGapAt})`);
      } finally {
        await close();
      }
    });
  }
});
