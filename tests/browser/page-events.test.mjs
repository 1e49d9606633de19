// The editor tells the page what changed (a bubbling `fatpad-change` event from its canvas)
// instead of the page polling it; the autosave is debounced over a long drag and the pose it
// saved comes back after a reload; the distance map is measured in the worker and shown by the
// wasm, following the pose. Build first: scripts/build-web.
import { test } from "node:test";
import assert from "node:assert/strict";

import { countPoseWrites, GL_FLAGS, handleNamed, meanDiff, openBrowser, serveDist, shot, unexpected } from "./session.mjs";

const server = serveDist();

/** `test(name)` on a fresh editor (WebGL2) whose console stays clean: `body(page)`. */
function editorTest(name, body) {
  test(name, async () => {
    const { page, messages, close } = await openBrowser(GL_FLAGS);
    try {
      await page.goto(`${server.url}?backend=webgl2`);
      await page.evaluate(() => window.fatpad.ready);
      await body(page);
      assert.deepEqual(unexpected(messages), []);
    } finally {
      await close();
    }
  });
}

/** Drags with the mouse from `from` by (dx, dy) in `steps` moves, `pause` ms apart. */
async function mouseDrag(page, from, { dx, dy, steps, pause }) {
  await page.mouse.move(from.x, from.y);
  await page.mouse.down();
  for (let i = 1; i <= steps; i++) {
    await page.mouse.move(from.x + (dx * i) / steps, from.y + (dy * i) / steps);
    if (pause) await page.waitForTimeout(pause);
  }
  await page.mouse.up();
}

editorTest("changes arrive as events; nothing polls the wasm while the page is idle", async (page) => {
  await page.waitForFunction(() => /0 moves/.test(document.getElementById("figures").textContent));
  await page.evaluate(() => {
    const h = window.fatpad.handle;
    window.statsCalls = 0;
    const stats = h.stats.bind(h);
    h.stats = () => {
      window.statsCalls += 1;
      return stats();
    };
    window.changes = [];
    document.addEventListener("fatpad-change", (e) => window.changes.push(Array.from(e.detail)));
  });
  // Idle: the page reads nothing from the wasm (the old page polled stats() every 500 ms).
  await page.waitForTimeout(2500);
  assert.equal(await page.evaluate(() => window.statsCalls), 0, "stats() read while idle");
  const clock = await page.textContent("#figures");
  await page.waitForFunction((c) => document.getElementById("figures").textContent !== c, clock, { timeout: 10_000 });
  assert.equal(await page.evaluate(() => window.statsCalls), 0, "the clock ticks without the wasm");

  const h = await handleNamed(page, "brow.L.outer");
  await mouseDrag(page, h, { dx: 0, dy: -25, steps: 12, pause: 0 });
  await page.waitForFunction(() => /1 move · 0 undos/.test(document.getElementById("figures").textContent));
  const changes = await page.evaluate(() => window.changes);
  const kinds = new Set(changes.flat());
  assert.ok(kinds.has("pose") && kinds.has("figures") && kinds.has("history"), JSON.stringify(changes));
  assert.ok(changes.every((c) => new Set(c).size === c.length), "each kind once per event");
  assert.ok(changes.filter((c) => c.includes("pose")).length >= 2, "the pose changes during the drag");
  assert.deepEqual(changes.at(-1).includes("history"), true, "the release changes the history");
  assert.equal(await page.isDisabled("#undo"), false, "undo offered after the event");
  // An undo: a history event, the button state and the figures follow.
  await page.evaluate(() => {
    window.changes = [];
  });
  await page.click("#undo");
  await page.waitForFunction(() => /1 move · 1 undo/.test(document.getElementById("figures").textContent));
  assert.ok((await page.evaluate(() => window.changes)).some((c) => c.includes("history") && c.includes("pose")));
  assert.equal(await page.isDisabled("#undo"), true);
  assert.equal(await page.isDisabled("#redo"), false);
  // fatpad.events re-dispatches the same kinds for scripts on the page.
  const forwarded = await page.evaluate(async () => {
    const got = new Promise((r) => window.fatpad.events.addEventListener("change", (e) => r(e.detail), { once: true }));
    window.fatpad.redo();
    return got;
  });
  assert.ok(forwarded.includes("history"), JSON.stringify(forwarded));
});

editorTest("a long drag writes the autosave a few times, once more at its end, and a reload restores it", async (page) => {
  await countPoseWrites(page);
  const before = await page.evaluate(() => [window.fatpad.stats().autosaves, window.fatpad.stats().deforms]);
  const h = await handleNamed(page, "chin.center");
  const t0 = await page.evaluate(() => performance.now());
  await mouseDrag(page, h, { dx: 0, dy: 35, steps: 80, pause: 20 });
  const [writes, t1, stats] = await page.evaluate(() => [window.poseWrites, performance.now(), window.fatpad.stats()]);
  const moves = stats.deforms - before[1];
  console.log(`# a ${(t1 - t0).toFixed(0)} ms drag of ${moves} deformations: ${writes.length} autosave writes`);
  assert.ok(moves >= 40, `${moves} deformations`);
  // At most one write per started half second of the drag, plus the one at its end.
  assert.ok(writes.length >= 1 && writes.length <= Math.ceil((t1 - t0) / 500) + 1, `${writes.length} writes`);
  for (let i = 1; i < writes.length - 1; i++) assert.ok(writes[i] - writes[i - 1] >= 499, `writes ${writes}`);
  assert.equal(stats.autosaves - before[0], writes.length, "the wasm counts the same writes");
  const pose = await page.evaluate(() => window.fatpad.getPose());
  assert.ok(pose.handles["chin.center"], "the drag moved the chin");
  assert.deepEqual(JSON.parse(await page.evaluate(() => localStorage.getItem("fatpad.pose:public/rig.glb"))), pose, "the end of the drag is saved");
  const positions = await page.evaluate(() => Array.from(window.fatpad.positions()));
  await page.reload();
  await page.evaluate(() => window.fatpad.ready);
  assert.deepEqual(await page.evaluate(() => window.fatpad.getPose()), pose, "the reload restores the pose");
  assert.deepEqual(await page.evaluate(() => Array.from(window.fatpad.positions())), positions);
});

editorTest("the distance map is measured in the worker and follows the pose", async (page) => {
  const skin = await shot(page, "events-distance-skin");
  await page.click("#reference-toggle");
  await page.selectOption("#reference", "au12");
  await page.waitForFunction(() => window.fatpad.stats().distanceMaps >= 1, null, { timeout: 60_000 });
  await page.click("#ghost"); // the ghost off: only the face's colours are compared
  await page.selectOption("#view", "distance");
  const map = await shot(page, "events-distance-map");
  assert.ok(meanDiff(skin, map) > 0.02, `the distance map colours the face (${meanDiff(skin, map)})`);
  const n = await page.evaluate(() => window.fatpad.stats().distanceMaps);
  const h = await handleNamed(page, "upperLip.L.corner");
  await mouseDrag(page, h, { dx: 20, dy: -20, steps: 10, pause: 10 });
  // The worker measures the dragged pose and hands its map in; the face's colours change.
  await page.waitForFunction((k) => window.fatpad.stats().distanceMaps > k, n, { timeout: 60_000 });
  await page.evaluate(() => window.fatpad.measureReference());
  const moved = await shot(page, "events-distance-map-dragged");
  assert.ok(meanDiff(map, moved) > 0.001, `the map follows the pose (${meanDiff(map, moved)})`);
  // A map of the wrong size is refused with a message; the view stays.
  const refused = await page.evaluate(() => {
    try {
      window.fatpad.handle.set_distance_map(new Float32Array(3));
      return "accepted";
    } catch (e) {
      return e.message;
    }
  });
  assert.match(refused, /distance map of 3 values/);
});
