// The share link (a pose in the URL fragment: export link → open in a fresh profile → the same
// pose bit for bit; a damaged link leaves the autosaved pose) and tablet habits (two-finger tap
// undo, three-finger tap redo, neither stealing the two-finger pan or a two-handle drag; a long
// press on a handle names it), with touch through Chromium's input pipeline.
import { test } from "node:test";
import assert from "node:assert/strict";

import { GL_FLAGS, fingerTap, handleNamed, openBrowser, poseBits, serveDist, shot, touchDrag, unexpected } from "./session.mjs";

const server = serveDist();

test("a share link opens the same pose, bit for bit, in a fresh profile; a damaged one keeps the saved pose", async () => {
  const a = await openBrowser(GL_FLAGS, { permissions: ["clipboard-read", "clipboard-write"] });
  let link;
  let pose;
  try {
    await a.page.goto(`${server.url}?backend=webgl2`);
    await a.page.evaluate(() => window.fatpad.ready);
    // Offsets no decimal text rounds to: a drag's solve, plus awkward values through setPose.
    await a.page.evaluate(() =>
      window.fatpad.setPose({ handles: { "brow.L.outer": [(0.1 + 0.2) / 100, -1e-17, 1 / 300], "chin.center": [-0, 2 ** -40, -0.003] } }),
    );
    const h = await handleNamed(a.page, "noseTip.center");
    await touchDrag(a.page, a.cdp, [{ x: h.x, y: h.y, dx: 7, dy: -9 }]);
    pose = await poseBits(a.page);
    assert.equal(Object.keys(pose).length, 3, JSON.stringify(pose));
    await a.page.click("#file-toggle");
    await a.page.click("#copy-link");
    await a.page.waitForFunction(() => document.getElementById("progress-line").textContent === "Link to this pose copied");
    link = await a.page.evaluate(() => navigator.clipboard.readText());
    assert.equal(link, await a.page.evaluate(() => window.fatpad.shareLink()));
    assert.match(link, /^http:\/\/127\.0\.0\.1:\d+\/\?backend=webgl2#p1=[A-Za-z0-9_-]+$/);
    console.log(`# share link of a 3-handle pose: ${new URL(link).hash.length} characters of fragment`);
    assert.deepEqual(unexpected(a.messages), []);
  } finally {
    await a.close();
  }

  const b = await openBrowser(GL_FLAGS);
  try {
    await b.page.goto(link);
    await b.page.evaluate(() => window.fatpad.ready);
    assert.deepEqual(await poseBits(b.page), pose, "the same offsets, bit for bit");
    assert.equal(await b.page.evaluate(() => location.hash), "", "the fragment leaves the address bar");
    assert.equal(await b.page.isHidden("#error"), true);
    await shot(b.page, "share-link-opened");
    // One undo step on top of what was saved (nothing, in a fresh profile).
    await b.page.click("#undo");
    assert.deepEqual(await poseBits(b.page), {});
    await b.page.click("#redo");
    const saved = await b.page.evaluate(() => window.fatpad.getPose());
    // Damaged links: a message, the autosaved pose stays.
    const base = link.split("#")[0];
    const fragment = new URL(link).hash;
    for (const [bad, why] of [
      [`${fragment.slice(0, -6)}`, /cut short|base64/],
      ["#p1=@@@@", /not base64url/],
      [`#p1=AAAAAA${fragment.slice(10)}`, /another face/],
    ]) {
      await b.page.goto("about:blank");
      await b.page.goto(base + bad);
      await b.page.evaluate(() => window.fatpad.ready);
      await b.page.waitForSelector("#error:not([hidden])");
      const message = await b.page.textContent("#error");
      assert.match(message, /^Could not open the pose in the link: .*\. The saved pose is kept\.$/);
      assert.match(message, why);
      assert.deepEqual(await b.page.evaluate(() => window.fatpad.getPose()), saved);
    }
    await shot(b.page, "share-link-damaged");
    // A link pasted into the open tab (only the fragment changes) applies too.
    await b.page.evaluate(() => window.fatpad.reset());
    await b.page.evaluate((f) => {
      location.hash = f;
    }, fragment);
    await b.page.waitForFunction((n) => Object.keys(window.fatpad.getPose().handles).length === n, 3);
    assert.deepEqual(await poseBits(b.page), pose);
    assert.deepEqual(unexpected(b.messages), []);
  } finally {
    await b.close();
  }
});

test("two-finger tap undoes, three-finger tap redoes; pans and two-handle drags are untouched; a long press names a handle", async () => {
  const { page, messages, cdp, close } = await openBrowser(GL_FLAGS);
  try {
    await page.goto(`${server.url}?backend=webgl2`);
    await page.evaluate(() => window.fatpad.ready);
    const h = await handleNamed(page, "brow.L.outer");
    await touchDrag(page, cdp, [{ x: h.x, y: h.y, dx: 0, dy: -24 }]);
    const dragged = await poseBits(page);
    assert.ok(dragged["brow.L.outer"]);
    // A two-finger tap on the face — here on two handles — undoes, and moves neither.
    const [p, q] = [await handleNamed(page, "chin.center"), await handleNamed(page, "noseTip.center")];
    await fingerTap(page, [{ x: p.x + 3, y: p.y - 2 }, { x: q.x - 2, y: q.y + 3 }]);
    assert.deepEqual(await poseBits(page), {}, "undone");
    // Three fingers redo.
    await fingerTap(page, [{ x: 300, y: 300 }, { x: 480, y: 250 }, { x: 640, y: 320 }]);
    assert.deepEqual(await poseBits(page), dragged, "redone");
    // Nearly still is still a tap: each finger wanders 6 px.
    await fingerTap(page, [{ x: 300, y: 300 }, { x: 600, y: 300 }], { wobble: 6 });
    assert.deepEqual(await poseBits(page), {}, "undone by a slightly wobbly tap");
    await page.evaluate(() => window.fatpad.redo());

    // …but not one where a finger travels 14 px (a small pan, off the face), nor a slow one.
    await fingerTap(page, [{ x: 70, y: 520 }, { x: 890, y: 520 }], { wobble: 14 });
    assert.deepEqual(await poseBits(page), dragged, "a 14 px wobble is not a tap");
    await page.evaluate(() => {
      const canvas = document.getElementById("viewport");
      for (const [type, id] of [["pointerdown", 100], ["pointerdown", 101]]) canvas.dispatchEvent(new PointerEvent(type, { bubbles: true, pointerId: id, pointerType: "touch", clientX: 300 + id, clientY: 300, buttons: 1 }));
    });
    await page.evaluate(() => new Promise((r) => setTimeout(r, 400)));
    await page.evaluate(() => {
      const canvas = document.getElementById("viewport");
      for (const id of [100, 101]) canvas.dispatchEvent(new PointerEvent("pointerup", { bubbles: true, pointerId: id, pointerType: "touch", clientX: 300 + id, clientY: 300 }));
    });
    assert.deepEqual(await poseBits(page), dragged, "a 400 ms press is not a tap");
    // A two-finger pan: the camera moves, the pose and the history do not.
    const undoRedo = await page.evaluate(() => Array.from(window.fatpad.handle.can_undo_redo()));
    const c0 = await handleNamed(page, "chin.center");
    await touchDrag(page, cdp, [{ x: 150, y: 450, dx: 60, dy: 0 }, { x: 250, y: 450, dx: 60, dy: 0 }], { steps: 6 });
    const c1 = await handleNamed(page, "chin.center");
    assert.ok(c1.x > c0.x + 30, `panned ${c0.x} → ${c1.x}`);
    assert.deepEqual(await poseBits(page), dragged);
    assert.deepEqual(await page.evaluate(() => Array.from(window.fatpad.handle.can_undo_redo())), undoRedo);
    // A two-finger drag of two handles moves both, one undo step.
    const [l, r] = [await handleNamed(page, "upperLip.L.corner"), await handleNamed(page, "upperLip.R.corner")];
    await touchDrag(page, cdp, [{ x: l.x, y: l.y, dx: 14, dy: 0 }, { x: r.x, y: r.y, dx: -14, dy: 0 }], { steps: 6 });
    const [l1, r1] = [await handleNamed(page, "upperLip.L.corner"), await handleNamed(page, "upperLip.R.corner")];
    assert.ok(Math.abs(l1.x - l.x - 14) < 3 && Math.abs(r1.x - r.x + 14) < 3, `${l.x}→${l1.x}, ${r.x}→${r1.x}`);
    await page.evaluate(() => window.fatpad.undo());
    assert.deepEqual(await poseBits(page), dragged, "the two-handle drag was one step");

    // Long press on a handle: its name in a label; gone when the finger lifts.
    const n = await handleNamed(page, "noseTip.center");
    await cdp.send("Input.dispatchTouchEvent", { type: "touchStart", touchPoints: [{ x: n.x, y: n.y, id: 0 }] });
    await page.waitForSelector("#handle-label:not([hidden])", { timeout: 5000 });
    assert.equal(await page.textContent("#handle-label"), "noseTip.center");
    const box = await page.locator("#handle-label").boundingBox();
    assert.ok(box.y + box.height < n.y && Math.abs(box.x + box.width / 2 - n.x) < 2, JSON.stringify(box));
    await shot(page, "tablet-long-press");
    await cdp.send("Input.dispatchTouchEvent", { type: "touchEnd", touchPoints: [] });
    assert.equal(await page.isHidden("#handle-label"), true);
    assert.deepEqual(await poseBits(page), dragged, "a long press moves nothing");
    assert.deepEqual(unexpected(messages), []);
  } finally {
    await close();
  }
});
