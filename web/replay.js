// The reference panel's Replay: the scripted person of `fatpad study` (crates/fatpad-core/src/
// study.rs) shown on the face. The worker runs the study; this animates its drags one after
// the other from the rest pose: each kept drag moves its handle's offset smoothly to where the
// person left it (its marker lit), each undone drag flashes its marker. The whole replay is
// one undo step (WebHandle::replay_begin/show/end), and the last pose shown is the study's
// final pose exactly (its own pose file, not an interpolation).

/** Drags the scripted person makes: the study's headline figure is "after 10 drags". */
export const REPLAY_DRAGS = 10;

const sleep = (ms) => new Promise((resolve) => setTimeout(resolve, ms));
const frame = () => new Promise((resolve) => requestAnimationFrame(() => resolve()));

/** `{handles: {NAME: [x, y, z]}}` between two pose files: offsets mixed by `t` in [0, 1]. */
function mixPoses(from, to, t) {
  const handles = {};
  for (const name of new Set([...Object.keys(from.handles), ...Object.keys(to.handles)])) {
    const a = from.handles[name] ?? [0, 0, 0];
    const b = to.handles[name] ?? [0, 0, 0];
    handles[name] = a.map((x, i) => x + (b[i] - x) * t);
  }
  return { handles };
}

function marker(name) {
  return document.querySelector(`#handles .handle[data-name="${CSS.escape(name)}"]`);
}

/**
 * Animates `study` (the worker's `study` result) on the face. `show(poseJson)` shows a pose
 * without an undo step; `say(text)` writes the progress line; `stopped()` ends it early
 * (the pose shown then stays). `dragMs` is the time of one kept drag. Resolves with the
 * number of drags shown.
 */
export async function animateReplay(study, { show, say, stopped, dragMs = 450 }) {
  let from = { handles: {} };
  show(JSON.stringify(from));
  let shown = 0;
  for (const [k, drag] of study.drags.entries()) {
    if (stopped()) break;
    const mm = (drag.rms * 1000).toFixed(3);
    const lit = marker(drag.handle);
    lit?.classList.add(drag.kept ? "replayed" : "replay-undone");
    say(`Drag ${k + 1} of ${study.drags.length}: ${drag.handle}${drag.kept ? "" : " (undone)"} · RMS ${mm} mm`);
    if (drag.kept) {
      const to = JSON.parse(drag.pose);
      const start = performance.now();
      for (;;) {
        const t = Math.min(1, (performance.now() - start) / Math.max(1, dragMs));
        const eased = t * t * (3 - 2 * t);
        show(t < 1 ? JSON.stringify(mixPoses(from, to, eased)) : drag.pose);
        if (t >= 1 || stopped()) break;
        await frame();
      }
      from = to;
    } else {
      await sleep(dragMs / 3);
    }
    lit?.classList.remove("replayed", "replay-undone");
    shown = k + 1;
  }
  if (!stopped()) show(study.pose);
  return shown;
}
