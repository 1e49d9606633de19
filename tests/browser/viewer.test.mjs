// End-to-end: the built page (dist/) in headless Chromium, once on WebGPU and once on WebGL2.
// Build first: scripts/build-web. Run: node --test tests/browser/
import { after, before, describe, test } from "node:test";
import assert from "node:assert/strict";
import { existsSync, mkdirSync, mkdtempSync, rmSync, writeFileSync } from "node:fs";
import { tmpdir } from "node:os";
import { dirname, join } from "node:path";
import { fileURLToPath } from "node:url";
import { chromium } from "playwright-core";

import { BASE_FLAGS, CHROMIUM, WEBGL_FLAGS, WEBGPU_FLAGS, consoleProblem } from "./chromium.mjs";
import { writeFixtures } from "./fixtures.mjs";
import { coverage, decodePng, pixel } from "./png.mjs";
import { serve } from "./server.mjs";

const ROOT = join(dirname(fileURLToPath(import.meta.url)), "..", "..");
const DIST = join(ROOT, "dist");
const OUT = join(ROOT, "tests", "out");

let server;
let fixtures;
let defaultModel;
const profiles = [];

before(async () => {
  assert.ok(existsSync(join(DIST, "index.html")), "dist/index.html is missing: run scripts/build-web first");
  assert.ok(existsSync(CHROMIUM), `no Chromium at ${CHROMIUM} (apt-get install chromium, or set CHROMIUM)`);
  mkdirSync(OUT, { recursive: true });
  fixtures = mkdtempSync(join(tmpdir(), "fatpad-fixtures-"));
  writeFixtures(fixtures);
  server = await serve({ "/": DIST, "/fixtures/": fixtures });
  // The default face's rig is part of every build (public/rig.glb).
  assert.ok(existsSync(join(DIST, "public", "rig.glb")), "dist/public/rig.glb is missing");
  defaultModel = "";
});

after(async () => {
  await server?.close();
  for (const dir of [fixtures, ...profiles]) if (dir) rmSync(dir, { recursive: true, force: true });
});

/** Opens a fresh browser profile with `flags`; returns { context, page, messages }. */
async function open(flags, { deviceScaleFactor = 1 } = {}) {
  const profile = mkdtempSync(join(tmpdir(), "fatpad-chromium-"));
  profiles.push(profile);
  const context = await chromium.launchPersistentContext(profile, {
    executablePath: CHROMIUM,
    headless: true,
    args: flags,
    viewport: { width: 960, height: 600 },
    deviceScaleFactor,
  });
  const page = context.pages()[0] ?? (await context.newPage());
  const messages = [];
  page.on("console", (m) => {
    if (consoleProblem(m)) messages.push(`${m.type()}: ${m.text()}${/^Failed to load resource/.test(m.text()) ? ` (${m.location()?.url})` : ""}`);
  });
  page.on("pageerror", (e) => messages.push(`pageerror: ${e.message}`));
  return { context, page, messages };
}

/** Screenshot → decoded image, also saved to tests/out/NAME.png. */
async function shot(page, name) {
  await page.evaluate(() => new Promise((r) => requestAnimationFrame(() => requestAnimationFrame(r))));
  const png = await page.screenshot();
  writeFileSync(join(OUT, `${name}.png`), png);
  return decodePng(png);
}

/** Mean RGB of the pixels that differ from `bg` (the drawn model). */
function modelColour(img, bg) {
  const sum = [0, 0, 0];
  let n = 0;
  for (let y = 0; y < img.height; y += 3) {
    for (let x = 0; x < img.width; x += 3) {
      const p = pixel(img, x, y);
      if (Math.abs(p[0] - bg[0]) + Math.abs(p[1] - bg[1]) + Math.abs(p[2] - bg[2]) > 30) {
        p.forEach((c, k) => (sum[k] += c));
        n++;
      }
    }
  }
  return sum.map((s) => s / Math.max(n, 1));
}

/** Share of pixels of the whole image that changed between `a` and `b`. */
function changed(a, b) {
  let differ = 0, total = 0;
  for (let i = 0; i < a.data.length; i += 16) {
    total++;
    if (Math.abs(a.data[i] - b.data[i]) + Math.abs(a.data[i + 1] - b.data[i + 1]) + Math.abs(a.data[i + 2] - b.data[i + 2]) > 30) differ++;
  }
  return differ / total;
}

const RUNS = [
  { name: "WebGPU", flags: [...BASE_FLAGS, ...WEBGPU_FLAGS], query: "", deviceScaleFactor: 1 },
  // Without the WebGPU flags navigator.gpu still exists but gives no adapter: this exercises the
  // automatic fallback onto a fresh canvas. Chromium itself warns about the failed probe; that
  // one message is expected. A device pixel ratio of 2 checks the drawing buffer follows it.
  {
    name: "WebGL2",
    flags: [...BASE_FLAGS, ...WEBGL_FLAGS],
    query: "",
    deviceScaleFactor: 2,
    label: "WebGL2 fallback",
    expectedMessages: ["warning: No available adapters."],
  },
  // The explicit override, with WebGPU available: no probe, so no message at all.
  { name: "WebGL2", flags: [...BASE_FLAGS, ...WEBGPU_FLAGS], query: "backend=webgl2", deviceScaleFactor: 1, label: "WebGL2 forced" },
];

for (const run of RUNS) {
  const label = run.label ?? run.name;
  describe(label, () => {
    test(`draws the face lit, orbits, reports ${run.name}, logs nothing`, async () => {
      const { context, page, messages } = await open(run.flags, run);
      try {
        const query = [run.query, defaultModel].filter(Boolean).join("&");
        const t0 = Date.now();
        await page.goto(server.url + (query ? `?${query}` : ""));
        const backend = await page.evaluate(() => window.fatpad.ready);
        const wall = Date.now() - t0;
        assert.equal(backend, run.name);
        assert.equal(await page.evaluate(() => window.fatpad.backend()), run.name);
        assert.match(await page.textContent("#status"), new RegExp(`^${run.name}\\b.*triangles`));
        assert.equal(await page.isHidden("#error"), true, await page.textContent("#error"));

        const stats = await page.evaluate(() => window.fatpad.stats());
        // The drawing buffer follows the CSS size times the device pixel ratio (sharp image).
        assert.equal(stats.width, 960 * run.deviceScaleFactor);
        assert.equal(stats.height, 600 * run.deviceScaleFactor);
        assert.ok(stats.triangles > 0 && stats.frames >= 1, JSON.stringify(stats));
        console.log(`# ${label}: first frame at ${stats.firstFrameMs.toFixed(0)} ms after navigation start ` +
          `(ready after ${wall} ms wall), ${stats.triangles} triangles, ${stats.samples}x MSAA, ${stats.width}x${stats.height}`);

        const slug = label.replace(/\s+/g, "-").toLowerCase();
        const first = await shot(page, `${slug}-front`);
        const bg = pixel(first, 2, 2);
        // The same backdrop on every backend: linear (0.018, 0.022, 0.030) is sRGB (36, 41, 48).
        assert.ok(Math.max(...bg.map((c, k) => Math.abs(c - [36, 41, 48][k]))) <= 3, `background ${bg}`);
        const cover = coverage(first, bg);
        assert.ok(cover > 0.2, `the model covers ${(cover * 100).toFixed(1)}% of the centre`);
        const [r, g, b] = modelColour(first, bg);
        // Lit skin: bright enough and warm (not black, not unlit grey, not inside-out dark).
        assert.ok(r > 90 && r > b + 20, `model colour ${[r, g, b].map(Math.round)}`);

        // Orbit: drag from beside the head (not on a handle) to the right.
        await page.mouse.move(300, 300);
        await page.mouse.down();
        await page.mouse.move(400, 290, { steps: 8 });
        await page.mouse.move(500, 280, { steps: 8 });
        await page.mouse.up();
        const orbited = await shot(page, `${slug}-orbit`);
        const moved = changed(first, orbited);
        assert.ok(moved > 0.005, `orbit changed ${(moved * 100).toFixed(2)}% of the image`);

        // Double click frames the model again: back to the first image.
        await page.mouse.dblclick(300, 300);
        const framed = await shot(page, `${slug}-framed`);
        assert.ok(changed(first, framed) < moved / 2, "double click returns to the front view");

        // Wheel towards the screen zooms in: the model covers more of the centre.
        await page.mouse.move(480, 300);
        await page.mouse.wheel(0, -400);
        const zoomed = await shot(page, `${slug}-zoomed`);
        assert.ok(coverage(zoomed, bg) > cover, "wheel zooms in");

        assert.deepEqual(messages, run.expectedMessages ?? [], "console errors or warnings");
      } finally {
        await context.close();
      }
    });
  });
}

test("a broken or missing model shows a readable message", async () => {
  const { context, page, messages } = await open([...BASE_FLAGS, ...WEBGL_FLAGS]);
  try {
    for (const [model, expected] of [
      ["fixtures/broken.glb", /Could not read the model “fixtures\/broken\.glb”: ./],
      ["fixtures/blob.glb", /Could not read the model “fixtures\/blob\.glb”: this glTF has no fatpad rig/],
      ["fixtures/none.glb", /Could not load the model “fixtures\/none\.glb”: HTTP 404/],
      ["<img src=x onerror=alert(1)>.glb", /Could not load the model “<img src=x onerror=alert\(1\)>\.glb”/],
    ]) {
      await page.goto(`${server.url}?backend=webgl2&model=${encodeURIComponent(model)}`);
      const outcome = await page.evaluate(() => window.fatpad.ready.then(() => "resolved", (e) => e.message));
      assert.match(outcome, expected);
      assert.equal(await page.isVisible("#error"), true);
      assert.match(await page.textContent("#error"), expected);
      // Text, not markup.
      assert.equal(await page.locator("#error img").count(), 0);
      // The GPU is still up and the backend shown.
      assert.equal(await page.evaluate(() => window.fatpad.backend()), "WebGL2");
    }
    await shot(page, "broken-model");
    // Only the browser's own network error for the two missing files, named.
    const missing = /^error: Failed to load resource: the server responded with a status of 404 \(Not Found\) \(http:\/\/127\.0\.0\.1:\d+\/(fixtures\/none\.glb|%3Cimg%20src=x%20onerror=alert\(1\)%3E\.glb)\)$/;
    assert.equal(messages.filter((m) => missing.test(m)).length, 2, JSON.stringify(messages));
    const unexpected = messages.filter((m) => !missing.test(m));
    assert.deepEqual(unexpected, []);
  } finally {
    await context.close();
  }
});
