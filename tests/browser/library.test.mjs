// End-to-end: the editor's pose library panel on the default face in headless Chromium —
// save, thumbnails, apply (one undo step), blend slider, rename / delete / reorder, autosave
// across a reload, import / export (corrupted files and other faces refused, remapped by handle
// name), the library .glb (Khronos validator 0/0; export time for 20 expressions printed) and
// the ARKit weights from the worker. Build first: scripts/build-web.
import { after, before, describe, test } from "node:test";
import assert from "node:assert/strict";
import { mkdirSync, mkdtempSync, readFileSync, rmSync, writeFileSync } from "node:fs";
import { tmpdir } from "node:os";
import { dirname, join } from "node:path";
import { fileURLToPath } from "node:url";
import { chromium } from "playwright-core";
import validator from "gltf-validator";

import { BASE_FLAGS, CHROMIUM, WEBGPU_FLAGS, consoleProblem } from "./chromium.mjs";
import { decodePng } from "./png.mjs";
import { serve } from "./server.mjs";

const ROOT = join(dirname(fileURLToPath(import.meta.url)), "..", "..");
const DIST = join(ROOT, "dist");
const OUT = join(ROOT, "tests", "out");
const FLAGS = [...BASE_FLAGS, ...WEBGPU_FLAGS];

let server;
const profiles = [];

before(async () => {
  mkdirSync(OUT, { recursive: true });
  server = await serve({ "/": DIST });
});

after(async () => {
  await server?.close();
  for (const dir of profiles) rmSync(dir, { recursive: true, force: true });
});

async function open(query = "") {
  const profile = mkdtempSync(join(tmpdir(), "fatpad-library-"));
  profiles.push(profile);
  const context = await chromium.launchPersistentContext(profile, {
    executablePath: CHROMIUM, headless: true, args: FLAGS, viewport: { width: 1100, height: 760 }, hasTouch: true,
  });
  const page = context.pages()[0] ?? (await context.newPage());
  const messages = [];
  page.on("console", (m) => {
    if (consoleProblem(m)) messages.push(`${m.type()}: ${m.text()}`);
  });
  page.on("pageerror", (e) => messages.push(`pageerror: ${e.message}`));
  await page.goto(server.url + query);
  await page.evaluate(() => window.fatpad.ready);
  return { context, page, messages, profile };
}

/** Poses of the default template: brows up, mouth corners up and out, jaw down. */
const POSES = {
  surprise: { handles: { "brow.L.outer": [0, 0.012, 0.002], "brow.R.outer": [0, 0.012, 0.002], "brow.L.inner": [0, 0.01, 0], "brow.R.inner": [0, 0.01, 0] } },
  frown: { handles: { "brow.L.inner": [-0.002, -0.004, 0], "brow.R.inner": [0.002, -0.004, 0], "chin.center": [0, -0.012, 0] } },
};

/** A pose of `n` handles of the face moved by `scale` metres each (distinct per `seed`). */
function somePose(names, seed, scale = 0.003) {
  const handles = {};
  names.slice(0, 6).forEach((name, k) => {
    const a = seed * 1.7 + k;
    handles[name] = [scale * Math.sin(a) * 0.5, scale * Math.cos(a), scale * 0.3];
  });
  return { handles };
}

/** The JSON and binary chunk of a .glb. */
function readGlb(bytes) {
  const buf = Buffer.from(bytes);
  assert.equal(buf.readUInt32LE(0), 0x46546c67, "glTF magic");
  const jsonLength = buf.readUInt32LE(12);
  const json = JSON.parse(buf.subarray(20, 20 + jsonLength).toString("utf8"));
  const binStart = 20 + jsonLength;
  const bin = binStart < buf.length ? buf.subarray(binStart + 8, binStart + 8 + buf.readUInt32LE(binStart)) : Buffer.alloc(0);
  return { json, bin };
}

/** A float VEC3 accessor of a .glb as a Float32Array (dense or sparse). */
function vec3(glb, index) {
  const { json, bin } = glb;
  const acc = json.accessors[index];
  assert.equal(acc.componentType, 5126);
  assert.equal(acc.type, "VEC3");
  const out = new Float32Array(acc.count * 3);
  const floats = (view, offset, n) => {
    const bv = json.bufferViews[view];
    const stride = bv.byteStride ?? 12;
    const base = (bv.byteOffset ?? 0) + (offset ?? 0);
    return (i, k) => bin.readFloatLE(base + i * stride + 4 * k);
  };
  if (acc.bufferView !== undefined) {
    const at = floats(acc.bufferView, acc.byteOffset, acc.count);
    for (let i = 0; i < acc.count; i++) for (let k = 0; k < 3; k++) out[3 * i + k] = at(i, k);
  }
  if (acc.sparse) {
    const { count, indices, values } = acc.sparse;
    const ibv = json.bufferViews[indices.bufferView];
    const ibase = (ibv.byteOffset ?? 0) + (indices.byteOffset ?? 0);
    const size = { 5121: 1, 5123: 2, 5125: 4 }[indices.componentType];
    const read = { 1: (o) => bin.readUInt8(o), 2: (o) => bin.readUInt16LE(o), 4: (o) => bin.readUInt32LE(o) }[size];
    const at = floats(values.bufferView, values.byteOffset, count);
    for (let j = 0; j < count; j++) {
      const i = read(ibase + j * size);
      for (let k = 0; k < 3; k++) out[3 * i + k] = at(j, k);
    }
  }
  return out;
}

/** The largest coordinate difference of two flat position arrays. */
function maxDiff(a, b) {
  assert.equal(a.length, b.length);
  let m = 0;
  for (let i = 0; i < a.length; i++) m = Math.max(m, Math.abs(a[i] - b[i]));
  return m;
}

const poseOf = (page) => page.evaluate(() => window.fatpad.getPose());

describe("Export mesh", () => {
  test("baked and as a morph target: validator 0/0; the posed face as base, or the rest base plus a named target of weight 1", async () => {
    const { context, page, messages } = await open();
    try {
      const rest = await page.evaluate(() => Array.from(window.fatpad.restPositions()));
      await page.evaluate((p) => window.fatpad.setPose(p), POSES.surprise);
      await page.evaluate(() => new Promise((r) => requestAnimationFrame(() => requestAnimationFrame(r))));
      const posed = await page.evaluate(() => Array.from(window.fatpad.positions()));
      assert.ok(maxDiff(posed, rest) > 0.001, `the pose moved the face (${maxDiff(posed, rest)} m)`);
      const validate = async (bytes) => {
        const report = await validator.validateBytes(new Uint8Array(bytes));
        const issues = report.issues.messages.map((m) => `${m.code} ${m.pointer ?? ""}: ${m.message}`);
        assert.equal(report.issues.numErrors, 0, issues.join("\n"));
        assert.equal(report.issues.numWarnings, 0, issues.join("\n"));
      };
      const unitsOf = (glb) => glb.json.meshes[0].extras.targetNames;

      // Baked: the posed vertices are the base; the expression units stay on top at weight 0.
      const baked = await page.evaluate(() => Array.from(window.fatpad.exportMesh("glb")));
      await validate(baked);
      const b = readGlb(baked);
      const bPrim = b.json.meshes[0].primitives[0];
      assert.ok(maxDiff(vec3(b, bPrim.attributes.POSITION), posed) < 1e-6, "base = the posed face");
      assert.equal(unitsOf(b).length, 52);
      assert.ok(!unitsOf(b).includes("pose"));

      // As a morph target: the rest base, the pose a target named "pose" with weight 1.
      const asTarget = await page.evaluate(() => Array.from(window.fatpad.exportMesh("glb", { asTarget: "pose" })));
      await validate(asTarget);
      const t = readGlb(asTarget);
      const mesh = t.json.meshes[0];
      const prim = mesh.primitives[0];
      assert.ok(maxDiff(vec3(t, prim.attributes.POSITION), rest) < 1e-6, "base = the rest face");
      const k = unitsOf(t).indexOf("pose");
      assert.equal(k, unitsOf(t).length - 1, "the pose after the 52 units");
      assert.equal(mesh.weights[k], 1);
      assert.ok(mesh.weights.slice(0, k).every((w) => w === 0), "the units stay at 0");
      const delta = vec3(t, prim.targets[k].POSITION);
      const shown = rest.map((r, i) => r + delta[i]);
      const err = maxDiff(shown, posed);
      console.log(`# as-target export: rest + "pose" target vs the page's posed face: max ${(err * 1e6).toFixed(2)} µm; sizes baked ${(baked.length / 1024).toFixed(0)} KB, as target ${(asTarget.length / 1024).toFixed(0)} KB`);
      assert.ok(err < 1e-6, `rest + target = the pose (${err} m)`);

      // The File menu offers both.
      await page.click("#file-toggle");
      const [d1] = await Promise.all([page.waitForEvent("download"), page.click("#export-glb")]);
      assert.equal(d1.suggestedFilename(), "posed-face.glb");
      await page.click("#file-toggle");
      const [d2] = await Promise.all([page.waitForEvent("download"), page.click("#export-glb-target")]);
      assert.equal(d2.suggestedFilename(), "posed-face-as-target.glb");
      assert.deepEqual([...readFileSync(await d2.path())], asTarget, "the menu's file is the same bytes");
      assert.deepEqual(messages, []);
    } finally {
      await context.close();
    }
  });
});

describe("pose library panel", () => {
  test("save with thumbnails, apply and blend as one undo step each, reorder, rename, delete, survive a reload", async () => {
    const { context, page, messages, profile } = await open();
    try {
      await page.click("#library-toggle");
      assert.equal(await page.isVisible("#library-panel"), true);
      // Save two poses through the panel's own controls.
      await page.evaluate((p) => window.fatpad.setPose(p), POSES.surprise);
      await page.fill("#library-name", "surprise");
      await page.click("#library-save");
      await page.evaluate((p) => window.fatpad.setPose(p), POSES.frown);
      await page.click("#library-save"); // no name typed: the proposed one
      let lib = await page.evaluate(() => window.fatpad.library());
      assert.deepEqual(lib.names, ["surprise", "Expression 2"]);
      assert.deepEqual(JSON.parse(lib.poses[0]), POSES.surprise);

      // Thumbnails: drawn by the page, one per expression, different from each other, not blank,
      // and the canvas still shows the current pose afterwards.
      const srcs = await page.$$eval("#library-strip img", (imgs) => imgs.map((i) => i.src));
      assert.equal(srcs.length, 2);
      const thumbs = srcs.map((s) => decodePng(Buffer.from(s.split(",")[1], "base64")));
      for (const t of thumbs) {
        assert.equal(t.width, 96);
        let lit = 0;
        for (let i = 0; i < t.data.length; i += 4) if (t.data[i] + t.data[i + 1] + t.data[i + 2] > 150) lit++;
        assert.ok(lit > 96 * 96 * 0.1, `a face in the thumbnail (${lit} lit pixels)`);
      }
      let differ = 0;
      for (let i = 0; i < thumbs[0].data.length; i += 4) {
        let d = 0;
        for (let c = 0; c < 3; c++) d += Math.abs(thumbs[0].data[i + c] - thumbs[1].data[i + c]);
        if (d > 6) differ++;
      }
      assert.ok(differ > 40, `the two expressions' thumbnails differ (${differ} pixels)`);
      assert.deepEqual(await poseOf(page), POSES.frown, "thumbnails never change the pose");
      writeFileSync(join(OUT, "library-panel.png"), await page.screenshot());

      // Tap a thumbnail: the pose, as one undo step.
      await page.evaluate(() => window.fatpad.reset());
      const undosBefore = await page.evaluate(() => window.fatpad.stats().undos);
      await page.tap("#library-strip li:nth-child(1) .apply");
      assert.deepEqual(await poseOf(page), POSES.surprise);
      await page.evaluate(() => window.fatpad.undo());
      assert.deepEqual(await poseOf(page), { handles: {} }, "one undo step back to rest");
      assert.equal(await page.evaluate(() => window.fatpad.stats().undos), undosBefore + 1);

      // The blend slider: 150 % of "surprise" over the rest pose, moved in several steps, is one
      // undo step; the offsets are 1.5 × the saved ones.
      await page.selectOption("#library-blend-which", "0");
      const box = await page.locator("#library-intensity").boundingBox();
      await page.mouse.move(box.x + 2, box.y + box.height / 2);
      await page.mouse.down();
      for (const f of [0.3, 0.6, 1.0]) await page.mouse.move(box.x + box.width * f, box.y + box.height / 2, { steps: 3 });
      await page.mouse.up();
      const blended = await poseOf(page);
      for (const [name, d] of Object.entries(POSES.surprise.handles)) {
        for (let k = 0; k < 3; k++) assert.ok(Math.abs(blended.handles[name][k] - 1.5 * d[k]) < 1e-12, `${name}[${k}]`);
      }
      await page.evaluate(() => window.fatpad.undo());
      assert.deepEqual(await poseOf(page), { handles: {} }, "the whole slider gesture is one step");
      await page.evaluate(() => window.fatpad.redo());
      assert.deepEqual(await poseOf(page), blended, "and one redo step forward");
      await page.evaluate(() => window.fatpad.undo());

      // Reorder with the arrows, rename in place, delete.
      await page.click('#library-strip li:nth-child(1) button[aria-label^="Move “surprise” right"]');
      lib = await page.evaluate(() => window.fatpad.library());
      assert.deepEqual(lib.names, ["Expression 2", "surprise"]);
      await page.click('#library-strip li:nth-child(1) button[aria-label^="Rename"]');
      await page.fill("#library-strip input.rename", "frown");
      await page.press("#library-strip input.rename", "Enter");
      assert.deepEqual((await page.evaluate(() => window.fatpad.library())).names, ["frown", "surprise"]);
      // A duplicate name is refused with a message; nothing changes.
      await assert.rejects(page.evaluate(() => window.fatpad.renameExpression(0, "surprise")));
      assert.match(await page.textContent("#error"), /already an expression named/);
      await page.evaluate(() => window.fatpad.saveExpression("third"));
      await page.click('#library-strip li:nth-child(3) button[aria-label^="Delete"]');
      assert.deepEqual((await page.evaluate(() => window.fatpad.library())).names, ["frown", "surprise"]);

      // Reload: the library (and the pose) come back.
      await page.evaluate((p) => window.fatpad.setPose(p), POSES.frown);
      await page.reload();
      await page.evaluate(() => window.fatpad.ready);
      lib = await page.evaluate(() => window.fatpad.library());
      assert.deepEqual(lib.names, ["frown", "surprise"]);
      assert.deepEqual(JSON.parse(lib.poses[1]), POSES.surprise);
      assert.deepEqual(await poseOf(page), POSES.frown);
      assert.deepEqual(messages, []);
    } finally {
      await context.close();
      rmSync(profile, { recursive: true, force: true });
    }
  });

  test("reorder by dragging a thumbnail: with the mouse at once, with a finger after a hold; a swipe and a tap do not", async () => {
    const { context, page, messages } = await open();
    try {
      const names = await page.evaluate(() => window.fatpad.handles().map((h) => h.name));
      for (const [i, n] of ["a", "b", "c"].entries()) {
        await page.evaluate(([p, n]) => {
          window.fatpad.setPose(p);
          window.fatpad.saveExpression(n);
        }, [somePose(names, i), n]);
      }
      await page.click("#library-toggle");
      const pose = await poseOf(page);
      const undos = await page.evaluate(() => window.fatpad.stats().undos);
      const centre = async (n) => {
        const b = await page.locator(`#library-strip li:nth-child(${n}) .apply`).boundingBox();
        return { x: b.x + b.width / 2, y: b.y + b.height / 2 };
      };
      const namesNow = async () => (await page.evaluate(() => window.fatpad.library())).names;

      // Mouse: press on "a", drag past "c", release: moved, not applied.
      const a = await centre(1);
      const c = await centre(3);
      await page.mouse.move(a.x, a.y);
      await page.mouse.down();
      await page.mouse.move(a.x + 20, a.y, { steps: 4 });
      assert.equal(await page.locator("#library-strip li.dragging").count(), 1, "the item follows the pointer");
      await page.mouse.move(c.x + 30, c.y, { steps: 8 });
      await page.mouse.up();
      assert.deepEqual(await namesNow(), ["b", "c", "a"]);
      assert.deepEqual(await poseOf(page), pose, "a drag never applies the expression");
      assert.equal(await page.evaluate(() => window.fatpad.stats().undos), undos);
      assert.equal(await page.locator("#library-strip li.dragging").count(), 0);

      // Touch: a quick swipe over "c" toward "b" only scrolls (no reorder) …
      const cdp = await context.newCDPSession(page);
      const touch = (type, p) => cdp.send("Input.dispatchTouchEvent", { type, touchPoints: p ? [{ x: p.x, y: p.y, id: 1 }] : [] });
      let from = await centre(2);
      let to = await centre(1);
      await touch("touchStart", from);
      for (let k = 1; k <= 6; k++) await touch("touchMove", { x: from.x + ((to.x - 30 - from.x) * k) / 6, y: from.y });
      await touch("touchEnd");
      assert.deepEqual(await namesNow(), ["b", "c", "a"], "a swipe does not reorder");
      // … a hold, then the same move, drags "c" before "b".
      from = await centre(2);
      to = await centre(1);
      await touch("touchStart", from);
      await page.waitForTimeout(700);
      for (let k = 1; k <= 6; k++) await touch("touchMove", { x: from.x + ((to.x - 30 - from.x) * k) / 6, y: from.y });
      await touch("touchEnd");
      assert.deepEqual(await namesNow(), ["c", "b", "a"]);
      assert.deepEqual(await poseOf(page), pose);
      // A tap still applies.
      await page.tap("#library-strip li:nth-child(3) .apply");
      assert.deepEqual(await poseOf(page), JSON.parse((await page.evaluate(() => window.fatpad.library())).poses[2]));
      assert.deepEqual(messages, []);
    } finally {
      await context.close();
    }
  });

  test("import and export: round trip, corrupted files and other faces refused, same handles remapped", async () => {
    const { context, page, messages } = await open();
    try {
      await page.evaluate((p) => window.fatpad.setPose(p), POSES.surprise);
      await page.evaluate(() => window.fatpad.saveExpression("surprise"));
      const exported = await page.evaluate(() => window.fatpad.libraryJson());
      const file = JSON.parse(exported);
      assert.equal(file.fatpadLibrary, 1);
      assert.equal(file.rig.handles.length, 61);

      const before = { pose: await poseOf(page), library: await page.evaluate(() => window.fatpad.library()) };
      const bad = [
        ["{not json", /not valid JSON/],
        [JSON.stringify({ handles: {} }), /not a fatpad pose library/],
        [JSON.stringify({ ...file, fatpadLibrary: 7 }), /version 7/],
        [JSON.stringify({ ...file, poses: [{ name: "x", handles: { "brow.L.outer": [0, null, 0] } }] }), /finite/],
        [JSON.stringify({ ...file, rig: { ...file.rig, handles: ["a", "b"], fingerprint: "fnv1a64:0000000000000000" }, poses: [] }), /another face/],
      ];
      for (const [text, why] of bad) {
        await assert.rejects(page.evaluate((t) => window.fatpad.importLibrary(t), text));
        assert.match(await page.textContent("#error"), why, text.slice(0, 60));
        assert.deepEqual(await poseOf(page), before.pose);
        assert.deepEqual(await page.evaluate(() => window.fatpad.library()), before.library);
      }

      // The same handles on another version of the face: remapped by name, and said so.
      const other = { ...file, rig: { ...file.rig, weldedVertices: 999, fingerprint: "fnv1a64:0123456789abcdef" } };
      const note = await page.evaluate((t) => window.fatpad.importLibrary(t), JSON.stringify(other));
      assert.match(note, /by handle name/);
      assert.match(await page.textContent("#library-message"), /by handle name/);
      const lib = await page.evaluate(() => window.fatpad.library());
      assert.deepEqual(lib.names, ["surprise", "surprise 2"], "an imported name that is taken gets a number");
      assert.deepEqual(JSON.parse(lib.poses[1]), POSES.surprise);
      assert.deepEqual(messages.filter((m) => !/Could not import/.test(m)), []);
    } finally {
      await context.close();
    }
  });

  test("library .glb of 20 expressions passes the Khronos validator; ARKit weights come from the worker", async () => {
    const { context, page, messages } = await open();
    try {
      const names = await page.evaluate(() => window.fatpad.handles().map((h) => h.name));
      for (let i = 0; i < 20; i++) {
        await page.evaluate(([p, n]) => {
          window.fatpad.setPose(p);
          window.fatpad.saveExpression(n);
        }, [somePose(names.slice((i * 3) % 40), i), `expression ${i + 1}`]);
      }
      // Time in the page: the click-to-bytes path of File → Export library (.glb), worker included.
      const { bytes, ms } = await page.evaluate(async () => {
        await window.fatpad.exportLibraryGlb(); // the worker starts and loads the wasm
        const t0 = performance.now();
        const b = await window.fatpad.exportLibraryGlb();
        return { bytes: Array.from(b), ms: performance.now() - t0 };
      });
      console.log(`# library .glb of 20 expressions on the default face: ${ms.toFixed(1)} ms in the page (worker), ${(bytes.length / 1024).toFixed(0)} KB`);
      const glb = new Uint8Array(bytes);
      writeFileSync(join(OUT, "library-20.glb"), glb);
      const report = await validator.validateBytes(glb);
      const issues = report.issues.messages.map((m) => `${m.code} ${m.pointer ?? ""}: ${m.message}`);
      assert.equal(report.issues.numErrors, 0, issues.join("\n"));
      assert.equal(report.issues.numWarnings, 0, issues.join("\n"));
      assert.equal(report.info.animationCount, 20);

      // The File menu downloads the same file.
      await page.click("#file-toggle");
      const [download] = await Promise.all([page.waitForEvent("download"), page.click("#export-library-glb")]);
      assert.equal(download.suggestedFilename(), "pose-library.glb");

      // ARKit weights of the current pose, from the worker: 52 units in [0, 1].
      const arkit = await page.evaluate(() => window.fatpad.arkitWeights());
      const weights = Object.entries(arkit.weights);
      assert.equal(weights.length, 52);
      for (const [name, w] of weights) assert.ok(w >= 0 && w <= 1, `${name} ${w}`);
      assert.ok(Number.isFinite(arkit.residual_rms_mm) && arkit.residual_rms_mm < arkit.pose_rms_mm, JSON.stringify(arkit));
      await page.evaluate(() => window.fatpad.reset());
      const rest = await page.evaluate(() => window.fatpad.arkitWeights());
      assert.ok(Object.values(rest.weights).every((w) => w < 1e-6), "the rest pose is no unit at all");
      await page.click("#file-toggle");
      const [json] = await Promise.all([page.waitForEvent("download"), page.click("#export-arkit")]);
      assert.equal(json.suggestedFilename(), "arkit-weights.json");
      assert.deepEqual(messages, []);
    } finally {
      await context.close();
    }
  });
});
