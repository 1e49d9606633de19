// The page under faults (issue: hostile files, huge files, lost GPUs), in headless Chromium:
// a lost GPU device or WebGL context recovers by itself with the pose, the history and the view
// intact; a damaged or foreign autosave is set aside with a message; a worker that crashes in
// the middle of auto-pose or of the plain-GC coordinates leaves an error and a working editor;
// a 200 MB file is refused before it is read; a model on another origin is refused and says so.
// The autosave is debounced (not written on every pointermove).
import { describe, test } from "node:test";
import assert from "node:assert/strict";
import { createServer } from "node:http";
import { readFileSync } from "node:fs";
import { join } from "node:path";

import {
  BACKENDS, countPoseWrites, DIST, GL_FLAGS, handleNamed, meanDiff, openBrowser, poseBits, serveDist, shot, touchDrag,
  unexpected,
} from "./session.mjs";

const server = serveDist();

const statusLog = (page) =>
  page.evaluate(() => {
    window.statusSeen = [];
    const line = document.getElementById("status");
    new MutationObserver(() => window.statusSeen.push(line.textContent)).observe(line, { childList: true, characterData: true, subtree: true });
  });

for (const backend of BACKENDS) {
  describe(`GPU loss on ${backend.name}`, () => {
    test("the view comes back by itself with the pose, the history and the camera intact", async () => {
      const { page, messages, cdp, close } = await openBrowser(backend.flags);
      const slug = backend.name.toLowerCase();
      try {
        await page.goto(server.url + backend.query);
        assert.equal(await page.evaluate(() => window.fatpad.ready), backend.name);
        // A pose with history: two drags, one undone; the camera orbited a little.
        for (const [name, dy] of [["brow.L.outer", -20], ["chin.center", 16]]) {
          const h = await handleNamed(page, name);
          await touchDrag(page, cdp, [{ x: h.x, y: h.y, dx: 4, dy }]);
        }
        await page.evaluate(() => window.fatpad.undo());
        await touchDrag(page, cdp, [{ x: 80, y: 520, dx: 30, dy: -10 }], { steps: 5 });
        await page.selectOption("#view", "heat");
        const before = {
          pose: await poseBits(page),
          positions: await page.evaluate(() => Array.from(window.fatpad.positions())),
          handles: await page.evaluate(() => window.fatpad.handles().map((h) => [h.name, h.x.toFixed(3), h.y.toFixed(3)])),
          undoRedo: await page.evaluate(() => Array.from(window.fatpad.handle.can_undo_redo())),
        };
        const image0 = await shot(page, `fault-gpu-${slug}-before`);
        await statusLog(page);

        if (backend.name === "WebGPU") {
          await page.evaluate(() => window.fatpad.loseDeviceForTests());
        } else {
          await page.evaluate(() => {
            const gl = document.getElementById("viewport").getContext("webgl2");
            window.loseContext = gl.getExtension("WEBGL_lose_context");
            window.loseContext.loseContext();
          });
          await page.waitForFunction(() => window.fatpad.stats().gpuLost === true);
          // Editing goes on while the context is away: an undo and its redo.
          await page.evaluate(() => {
            window.fatpad.undo();
            window.fatpad.redo();
          });
          await page.evaluate(() => new Promise((r) => setTimeout(r, 300)));
          await page.evaluate(() => window.loseContext.restoreContext());
        }
        await page.waitForFunction(() => window.fatpad.stats().gpuRestores === 1 && !window.fatpad.stats().gpuLost, null, { timeout: 60_000 });
        const seen = await page.evaluate(() => window.statusSeen);
        assert.ok(seen.some((t) => /the GPU was (lost|destroyed).*restoring the view/.test(t)), JSON.stringify(seen));
        assert.match(await page.textContent("#status"), new RegExp(`^${backend.name} · restored after a GPU loss \\(once\\) · 6,388 triangles$`));
        assert.equal(await page.isHidden("#error"), true, await page.textContent("#error"));

        assert.deepEqual(await poseBits(page), before.pose, "the pose");
        assert.deepEqual(await page.evaluate(() => Array.from(window.fatpad.positions())), before.positions);
        assert.deepEqual(await page.evaluate(() => window.fatpad.handles().map((h) => [h.name, h.x.toFixed(3), h.y.toFixed(3)])), before.handles, "the camera");
        assert.deepEqual(await page.evaluate(() => Array.from(window.fatpad.handle.can_undo_redo())), before.undoRedo, "the history");
        assert.equal(await page.evaluate(() => window.fatpad.stats().view), "heat");
        const image1 = await shot(page, `fault-gpu-${slug}-restored`);
        const diff = meanDiff(image0, image1);
        assert.ok(diff < 1.5, `the restored frame differs from the one before by ${diff.toFixed(2)} per channel`);
        console.log(`# ${backend.name}: after the GPU loss the frame differs by ${diff.toFixed(3)} / 255 per channel`);

        // The editor goes on: undo, redo and a drag on the new device.
        await page.evaluate(() => window.fatpad.undo());
        await page.evaluate(() => window.fatpad.redo());
        assert.deepEqual(await poseBits(page), before.pose);
        const h = await handleNamed(page, "brow.R.outer");
        await touchDrag(page, cdp, [{ x: h.x, y: h.y, dx: 0, dy: -18 }]);
        const moved = await handleNamed(page, "brow.R.outer");
        assert.ok(moved.y < h.y - 12, `dragged ${h.y} → ${moved.y}`);
        const image2 = await shot(page, `fault-gpu-${slug}-after-drag`);
        assert.ok(meanDiff(image1, image2) > 0.01, "the new device draws the new pose");
        // Losing it again works the same (a second generation of device).
        if (backend.name === "WebGPU") {
          await page.evaluate(() => window.fatpad.loseDeviceForTests());
          await page.waitForFunction(() => window.fatpad.stats().gpuRestores === 2 && !window.fatpad.stats().gpuLost, null, { timeout: 60_000 });
        }
        assert.deepEqual(unexpected(messages, [/WebGL: CONTEXT_LOST_WEBGL: loseContext: context lost/]), []);
      } finally {
        await close();
      }
    });
  });
}

test("a damaged or foreign autosave is set aside with a message; the editor works", async () => {
  const { page, messages, cdp, close } = await openBrowser(GL_FLAGS);
  try {
    await page.goto(`${server.url}?backend=webgl2`);
    await page.evaluate(() => window.fatpad.ready);
    const key = "fatpad.pose:public/rig.glb";
    const aside = `fatpad.pose-set-aside:${key}`;
    const rest = await page.evaluate(() => Array.from(window.fatpad.restPositions()));
    for (const [text, reason] of [
      ['{"handles": {"brow.L.outer": [0, 0.01', /EOF while parsing|expected/],
      ['{"handles": {"tentacle.3": [0, 0.01, 0]}}', /tentacle\.3/],
      ["\u0000\u00ff<b>binary</b>", /expected value|invalid/],
      ['{"handles": {"brow.L.outer": [1e999, 0, 0]}}', /finite|number out of range/],
    ]) {
      await page.evaluate(([k, t]) => localStorage.setItem(k, t), [key, text]);
      await page.reload();
      assert.equal(await page.evaluate(() => window.fatpad.ready), "WebGL2", "the page starts");
      await page.waitForSelector("#error:not([hidden])");
      const message = await page.textContent("#error");
      assert.match(message, /The pose saved for “public\/rig\.glb” could not be used \(.*\); the face opens at rest\./);
      assert.match(message, reason);
      assert.ok(message.includes(aside), message);
      assert.equal(await page.locator("#error *").count(), 0, "text, not markup");
      assert.equal(await page.evaluate((k) => localStorage.getItem(k), aside), text, "the text is kept, byte for byte");
      assert.deepEqual(await page.evaluate(() => Array.from(window.fatpad.positions())), rest);
    }
    await shot(page, "fault-autosave-set-aside");
    // The editor works, and the new pose autosaves under the usual key.
    const h = await handleNamed(page, "brow.L.outer");
    await touchDrag(page, cdp, [{ x: h.x, y: h.y, dx: 0, dy: -20 }]);
    const pose = await page.evaluate(() => window.fatpad.getPose());
    assert.ok(pose.handles["brow.L.outer"]);
    assert.deepEqual(JSON.parse(await page.evaluate((k) => localStorage.getItem(k), key)), pose);
    assert.deepEqual(unexpected(messages), []);
  } finally {
    await close();
  }
});

test("the autosave is written at most every 0.5 s during a drag and once when it ends", async () => {
  const { page, messages, cdp, close } = await openBrowser(GL_FLAGS);
  try {
    await page.goto(`${server.url}?backend=webgl2`);
    await page.evaluate(() => window.fatpad.ready);
    await countPoseWrites(page);
    const h = await handleNamed(page, "chin.center");
    const t0 = await page.evaluate(() => performance.now());
    await touchDrag(page, cdp, [{ x: h.x, y: h.y, dx: 0, dy: 30 }], { steps: 30 });
    const [writes, t1, deforms] = await page.evaluate(() => [window.poseWrites, performance.now(), window.fatpad.stats().deforms]);
    const during = Math.ceil((t1 - t0) / 500);
    console.log(`# a ${(t1 - t0).toFixed(0)} ms drag of 30 moves: ${writes.length} autosave writes (was one per move)`);
    assert.ok(writes.length >= 1 && writes.length <= during + 1, `${writes.length} writes in ${(t1 - t0).toFixed(0)} ms`);
    for (let i = 1; i < writes.length - 1; i++) assert.ok(writes[i] - writes[i - 1] >= 499, `writes ${writes}`);
    assert.ok(deforms > writes.length + 10);
    assert.deepEqual(JSON.parse(await page.evaluate(() => localStorage.getItem("fatpad.pose:public/rig.glb"))), await page.evaluate(() => window.fatpad.getPose()));
    assert.deepEqual(unexpected(messages), []);
  } finally {
    await close();
  }
});

test("a worker crash in the middle of auto-pose or of plain GC shows an error; the editor goes on", async () => {
  const { page, messages, cdp, close } = await openBrowser(GL_FLAGS);
  try {
    await page.goto(`${server.url}?backend=webgl2`);
    await page.evaluate(() => window.fatpad.ready);
    // Mid plain-GC: the coordinates' job panics in the wasm halfway.
    await page.evaluate(() => window.fatpad.crashWorkerForTests("gc"));
    await page.click("#mode");
    await page.waitForFunction(() => /Computing plain-GC coordinates failed: the computation crashed: .*panic_for_tests/s.test(document.getElementById("error").textContent), null, { timeout: 120_000 });
    await page.waitForFunction(() => !document.getElementById("mode").disabled);
    assert.equal(await page.evaluate(() => window.fatpad.mode()), "fatpad");
    assert.equal(await page.getAttribute("#mode", "aria-pressed"), "false");
    assert.equal(await page.isHidden("#progress-line"), true);
    await shot(page, "fault-worker-gc-crash");
    // The editor works: a drag, its undo and redo.
    const h = await handleNamed(page, "brow.L.outer");
    await touchDrag(page, cdp, [{ x: h.x, y: h.y, dx: 0, dy: -20 }]);
    const dragged = await poseBits(page);
    assert.ok(dragged["brow.L.outer"]);
    await page.click("#undo");
    assert.deepEqual(await poseBits(page), {});
    await page.click("#redo");
    assert.deepEqual(await poseBits(page), dragged);
    // A later request starts a new worker: plain GC now works.
    await page.click("#mode");
    await page.waitForFunction(() => window.fatpad.stats().mode === "gc", null, { timeout: 120_000 });
    await page.click("#mode");
    await page.waitForFunction(() => window.fatpad.stats().mode === "fatpad");

    // Mid auto-pose.
    await page.click("#reference-toggle");
    await page.selectOption("#reference", "au12");
    await page.waitForFunction(() => document.getElementById("reference-rms").dataset.rms !== "");
    const rms0 = Number(await page.getAttribute("#reference-rms", "data-rms"));
    await page.evaluate(() => window.fatpad.crashWorkerForTests("fit"));
    const failed = await page.evaluate(() => window.fatpad.autoPose().then(() => "resolved", (e) => e.message));
    assert.match(failed, /the computation crashed: .*panic_for_tests/s);
    assert.match(await page.textContent("#error"), /Auto-pose failed: the computation crashed/);
    assert.deepEqual(await poseBits(page), dragged, "the pose is as it was");
    assert.equal(await page.isDisabled("#auto-pose"), false, "auto-pose can be asked again");
    await shot(page, "fault-worker-fit-crash");
    const h2 = await handleNamed(page, "chin.center");
    await touchDrag(page, cdp, [{ x: h2.x, y: h2.y, dx: 0, dy: 12 }]);
    await page.keyboard.press("Control+z");
    assert.deepEqual(await poseBits(page), dragged);
    // Again: a new worker, given the reference again, fits.
    await page.click("#auto-pose");
    await page.waitForFunction((r0) => {
      const rms = Number(document.getElementById("reference-rms").dataset.rms);
      return rms > 0 && rms < r0 * 0.9 && document.getElementById("auto-progress").hidden;
    }, rms0, { timeout: 120_000 });
    // The worker's panic is logged by its panic hook (in the worker's console).
    assert.deepEqual(unexpected(messages, [/panic_for_tests/]), []);
  } finally {
    await close();
  }
});

test("a 200 MB file is refused before it is read; a model on another origin is refused and says so", async () => {
  // Another origin: the same files on another port, counting the requests that reach it.
  let requests = 0;
  const rig = readFileSync(join(DIST, "public", "rig.glb"));
  const other = createServer((req, res) => {
    requests++;
    res.writeHead(200, { "content-type": "model/gltf-binary", "access-control-allow-origin": "*" }).end(rig);
  });
  await new Promise((r) => other.listen(0, "127.0.0.1", r));
  const otherUrl = `http://127.0.0.1:${other.address().port}/rig.glb`;
  const { page, messages, close } = await openBrowser(GL_FLAGS);
  try {
    await page.goto(`${server.url}?backend=webgl2`);
    await page.evaluate(() => window.fatpad.ready);
    const before = await page.evaluate(() => Array.from(window.fatpad.positions()));
    // Dropped: 200 MB, and nothing reads it.
    const outcome = await page.evaluate(async () => {
      const reads = [];
      for (const name of ["arrayBuffer", "text", "stream", "slice", "bytes"]) {
        const original = Blob.prototype[name];
        if (!original) continue;
        Blob.prototype[name] = function (...args) {
          reads.push(name);
          return original.apply(this, args);
        };
      }
      const file = new File([new Uint8Array(200_000_000)], "huge.glb", { type: "model/gltf-binary" });
      const dt = new DataTransfer();
      dt.items.add(file);
      document.dispatchEvent(new DragEvent("drop", { dataTransfer: dt, bubbles: true, cancelable: true }));
      await new Promise((r) => setTimeout(r, 300));
      return { reads, error: document.getElementById("error").textContent, max: window.fatpad.maxModelBytes() };
    });
    assert.deepEqual(outcome.reads, [], "the file was not read");
    assert.equal(outcome.max, 64 * 2 ** 20);
    assert.match(outcome.error, /Could not open the model “huge\.glb”: it is 200\.0 MB, larger than the 67\.1 MB this page opens/);
    assert.deepEqual(await page.evaluate(() => Array.from(window.fatpad.positions())), before);
    await shot(page, "fault-huge-file");

    // loadModel of another origin: refused before any request.
    const rejected = await page.evaluate((u) => window.fatpad.loadModel(u).then(() => "resolved", (e) => e.message), otherUrl);
    assert.match(rejected, /Could not load the model “http:\/\/127\.0\.0\.1:\d+\/rig\.glb”: it is on another origin \(http:\/\/127\.0\.0\.1:\d+\); this page opens models from its own origin \(http:\/\/127\.0\.0\.1:\d+\) only/);
    assert.equal(requests, 0);
    // And the CSP blocks a request to it whatever the page's code does.
    const csp = await page.evaluate(async (u) => {
      const violations = [];
      document.addEventListener("securitypolicyviolation", (e) => violations.push(e.violatedDirective));
      const result = await fetch(u).then(() => "fetched", (e) => e.name);
      await new Promise((r) => setTimeout(r, 100));
      return { result, violations };
    }, otherUrl);
    assert.deepEqual(csp, { result: "TypeError", violations: ["connect-src"] });
    assert.equal(requests, 0);
    assert.deepEqual(await page.evaluate(() => Array.from(window.fatpad.positions())), before);
    // ?model= on another origin: the page says why it shows no face.
    await page.goto(`${server.url}?backend=webgl2&model=${encodeURIComponent(otherUrl)}`);
    const start = await page.evaluate(() => window.fatpad.ready.then(() => "resolved", (e) => e.message));
    assert.match(start, /it is on another origin/);
    assert.match(await page.textContent("#error"), /it is on another origin \(http:\/\/127\.0\.0\.1:\d+\)/);
    assert.equal(requests, 0);
    await shot(page, "fault-other-origin");
    // Chromium's two lines about the one request the test made itself, and nothing else.
    const blocked = (m) =>
      m.type === "error" &&
      (/^Connecting to 'http:\/\/127\.0\.0\.1:\d+\/rig\.glb' violates the following Content Security Policy directive: "connect-src 'self'"\. The action has been blocked\.$/.test(m.text) ||
        /^Fetch API cannot load http:\/\/127\.0\.0\.1:\d+\/rig\.glb\. Refused to connect because it violates the document's Content Security Policy\.$/.test(m.text));
    assert.equal(messages.filter(blocked).length, 2, JSON.stringify(messages));
    assert.deepEqual(unexpected(messages.filter((m) => !blocked(m))), []);
  } finally {
    await close();
    await new Promise((r) => other.close(r));
  }
});
