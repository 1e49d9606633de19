// What the browser benchmarks share: order statistics and the pose that offsets every handle.

const sorted = (xs) => [...xs].sort((a, b) => a - b);

/** The q-quantile of `xs`, linearly interpolated; NaN for none. */
export const quantile = (xs, q) => {
  const s = sorted(xs);
  if (!s.length) return NaN;
  const pos = (s.length - 1) * q, lo = Math.floor(pos), hi = Math.ceil(pos);
  return s[lo] + (s[hi] - s[lo]) * (pos - lo);
};
export const median = (xs) => quantile(xs, 0.5);
export const mean = (xs) => xs.reduce((a, b) => a + b, 0) / xs.length;
export const summary = (xs) => ({ n: xs.length, median: median(xs), p95: quantile(xs, 0.95), mean: mean(xs), min: Math.min(...xs), max: Math.max(...xs) });

/** A few mm on every handle, varied in sign and size, never zero. */
export function everyHandlePose(names) {
  const handles = {};
  names.forEach((name, i) => {
    const mm = (k) => (((i * 7 + k * 3) % 5) + 1) * 0.001 * ((i + k) % 2 ? -1 : 1);
    handles[name] = [mm(0) * 0.6, mm(1), mm(2) * 0.5];
  });
  return { handles };
}
