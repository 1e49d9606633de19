// A 40-second soak in the test command (tests/browser/soak.mjs; `scripts/soak` runs the full
// 10 minutes): no console error, memory within bounds, the replay's pose equal to the session's.
import { test } from "node:test";
import assert from "node:assert/strict";

import { JS_HEAP_GROWTH_BOUND, WASM_GROWTH_BOUND, soak } from "./soak.mjs";

test("soak: a scripted session and its replay end in the same pose, memory bounded, no console error", { timeout: 300_000 }, async () => {
  const seconds = Number(process.env.SOAK_SECONDS ?? 40);
  // Short bursts: 40 s still see every kind of action, undos included.
  const result = await soak({ seconds, seed: 7, sampleEvery: 5, burst: [2, 5] });
  const first = result.samples[0];
  const last = result.samples.at(-1);
  console.log(`# soak ${seconds} s: ${result.actions} actions, ${result.drags} drags ${JSON.stringify(result.counts)}; JS heap ${(first.jsHeapUsed / 2 ** 20).toFixed(2)} → ${(last.jsHeapUsed / 2 ** 20).toFixed(2)} MiB, wasm ${(first.wasmBytes / 2 ** 20).toFixed(2)} → ${(last.wasmBytes / 2 ** 20).toFixed(2)} MiB`);
  assert.deepEqual(result.failures, []);
  // The bounds docs/soak.md states (soak.mjs checks them too; asserted here by name).
  const after = result.samples.filter((x) => x.seconds >= result.base.seconds);
  assert.ok(after.length >= 2, `samples past warm-up: ${after.length}`);
  const heapGrowth = Math.max(...after.map((x) => x.jsHeapUsed)) - result.base.jsHeapUsed;
  const wasmGrowth = last.wasmBytes - result.base.wasmBytes;
  assert.ok(heapGrowth <= JS_HEAP_GROWTH_BOUND, `JS heap +${heapGrowth} bytes past warm-up`);
  assert.ok(wasmGrowth <= WASM_GROWTH_BOUND, `wasm +${wasmGrowth} bytes past warm-up`);
  assert.ok(result.drags > 20 && result.counts.undo > 2, JSON.stringify(result.counts));
  assert.ok(Object.keys(result.pose).length > 0, "the session ends posed");
});
