// The model-viewer side of scripts/bench-web: opens ?model=URL in a full-page <model-viewer>
// and records, in page time (ms since performance.timeOrigin), when model-viewer says the model
// is drawn: its `load` event (dispatched after the model is in the scene and two animation
// frames), then one more animation frame. `window.bench` holds the figures, `bench.done` is set
// when they are final (or `bench.error` on failure).
const bench = (window.bench = { done: false, error: null });
const model = new URLSearchParams(location.search).get("model") ?? "/public/rig.glb";
const viewer = document.createElement("model-viewer");
viewer.setAttribute("alt", "benchmark model");
viewer.setAttribute("camera-controls", "");
viewer.addEventListener("load", () => {
  bench.loadMs = performance.now();
  requestAnimationFrame(() => {
    bench.firstFrameMs = performance.now();
    bench.done = true;
  });
});
viewer.addEventListener("poster-dismissed", () => (bench.posterDismissedMs = performance.now()));
viewer.addEventListener("model-visibility", (e) => {
  if (e.detail?.visible && bench.visibleMs === undefined) bench.visibleMs = performance.now();
});
viewer.addEventListener("error", (e) => {
  bench.error = `${e.detail?.type ?? "error"}: ${e.detail?.sourceError?.message ?? ""}`;
  bench.done = true;
});
viewer.setAttribute("src", model);
document.body.append(viewer);
