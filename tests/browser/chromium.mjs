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
