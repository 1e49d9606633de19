// The Chromium the browser tests and the benchmark drive, and its flags:
// headless, no network chatter, WebGL2 and WebGPU both rendering through SwiftShader.

export const CHROMIUM = process.env.CHROMIUM ?? "/usr/bin/chromium";

export const BASE_FLAGS = [
  "--headless=new",
  "--no-sandbox",
  "--disable-background-networking",
  "--disable-component-update",
  "--disable-sync",
  "--no-first-run",
  "--disable-quic",
];

// ANGLE on SwiftShader explicitly: with the default GL path, headless Chromium reads every
// WebGL frame back for its software compositor and warns "GPU stall due to ReadPixels" even for
// a page that only clears a canvas.
export const WEBGL_FLAGS = ["--use-angle=swiftshader"];

// Without all of these, requestAdapter() returns null or the WebGPU canvas stays black.
export const WEBGPU_FLAGS = [
  "--enable-unsafe-webgpu",
  "--enable-features=Vulkan",
  "--use-vulkan=swiftshader",
  "--use-angle=swiftshader",
  "--enable-unsafe-swiftshader",
];

/**
 * ANGLE's own performance hints ("GL Driver Message (OpenGL, Performance, …)"), which Chromium
 * prints as console warnings when its command-buffer bookkeeping runs low in a long session
 * (e.g. "Running out of reserved outsideRenderPass queueSerial"). They describe the browser's
 * driver's bookkeeping, not an error of the page; every other
 * warning still fails. Errors of the driver ("GL Driver Message (OpenGL, Error, …)") still fail.
 */
export const DRIVER_PERFORMANCE_HINT = /^\[\.WebGL-[0-9a-fx]+\]GL Driver Message \(OpenGL, Performance,/;

/** Whether a Playwright console message fails a test: any error, any warning but a driver performance hint. */
export const consoleProblem = (m) =>
  m.type() === "error" || (m.type() === "warning" && !DRIVER_PERFORMANCE_HINT.test(m.text()));
