// Tablet habits the page adds to the wasm's own touch handling: a long press on a handle shows
// its name in a small label beside the finger. (Two- and three-finger taps for undo / redo are
// recognised in the wasm, crates/fatpad-web/src/tablet.rs, where they must not move handles.)

/** A press held this long without travelling shows the name, ms. */
export const LONG_PRESS_MS = 500;
/** …travelling at most this far, CSS px. */
const LONG_PRESS_SLOP_PX = 10;

/**
 * Watches touch and pen presses inside `area` (they bubble from the canvas, whichever canvas the
 * wasm draws on). When one holds still on a handle for LONG_PRESS_MS, `label` shows the handle's
 * name (text only) above the handle's marker until the finger lifts.
 */
export function watchLongPress(area, label) {
  let press = null;
  const hide = () => {
    clearTimeout(press?.timer);
    press = null;
    label.hidden = true;
  };
  area.addEventListener("pointerdown", (e) => {
    if (e.pointerType === "mouse" || e.target.tagName !== "CANVAS") return;
    hide();
    const start = { id: e.pointerId, x: e.clientX, y: e.clientY };
    press = {
      ...start,
      timer: setTimeout(() => {
        // The wasm took hold of the handle under the finger on pointerdown, if there was one.
        const held = [...document.querySelectorAll("#handles .handle.held")];
        if (held.length !== 1) return;
        const box = held[0].getBoundingClientRect();
        label.textContent = held[0].dataset.name ?? "";
        label.style.left = `${box.left + box.width / 2}px`;
        label.style.top = `${box.top}px`;
        label.hidden = false;
      }, LONG_PRESS_MS),
    };
  });
  area.addEventListener("pointermove", (e) => {
    if (press && e.pointerId === press.id && Math.hypot(e.clientX - press.x, e.clientY - press.y) > LONG_PRESS_SLOP_PX) {
      clearTimeout(press.timer);
    }
  });
  for (const type of ["pointerup", "pointercancel"]) {
    area.addEventListener(type, (e) => {
      if (press && e.pointerId === press.id) hide();
    });
  }
}
