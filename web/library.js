// The pose library panel of the editor: save the pose under a name, a strip of thumbnails
// (tap to apply, one undo step), rename, delete, reorder with arrows, a blend slider (one
// saved expression layered on the pose at 0–150 %, one undo step per slider gesture), reorder by
// dragging a thumbnail along the strip (mouse and pen at once, touch after a short hold, so a
// swipe still scrolls the strip),
// import / export as one JSON file, and the File menu's library .glb and ARKit weights.
//
// The model and the file format are Rust (fatpad_editor::Library, fatpad_gltf::library); the
// wasm autosaves the library beside the pose. Thumbnails are drawn by the wasm into the
// canvas, one expression at a time, and copied from it in the same task (a canvas is only
// readable in the task that drew it), so the page never shows them. Names reach the page as
// text only.

const THUMB = 96;
/** A touch must hold this long (ms) on a thumbnail before it drags it. */
export const DRAG_HOLD_MS = 350;
/** A press travelling further than this (CSS px) is a drag (mouse, pen) or a swipe (touch). */
const DRAG_SLOP_PX = 8;

/** Adds the library to `fatpad` (window.fatpad) and wires the panel. */
export function installLibrary(fatpad, { call, fail, after, download, worker, pickFile }) {
  const $ = (id) => document.getElementById(id);
  const panel = $("library-panel");
  const strip = $("library-strip");
  const message = $("library-message");
  /** pose JSON → thumbnail data URL. */
  const thumbnails = new Map();
  let selected = -1;

  const state = () => call((h) => h.library());

  function say(text) {
    message.textContent = text;
    message.hidden = !text;
  }

  /** Draws the thumbnails the strip lacks (all in one wasm call). */
  function drawThumbnails(lib) {
    const missing = [];
    lib.poses.forEach((pose, i) => {
      if (!thumbnails.has(pose)) missing.push(i);
    });
    if (missing.length === 0) return;
    const out = document.createElement("canvas");
    out.width = THUMB;
    out.height = THUMB;
    const ctx = out.getContext("2d");
    call((h) =>
      h.library_thumbnails(Uint32Array.from(missing), (i, canvas) => {
        // The face (the front of the framed head, a little below its middle), square.
        const side = Math.min(canvas.width, canvas.height) * 0.46;
        const sx = (canvas.width - side) / 2;
        const sy = (canvas.height - side) / 2 + side * 0.12;
        ctx.clearRect(0, 0, THUMB, THUMB);
        ctx.drawImage(canvas, sx, sy, side, side, 0, 0, THUMB, THUMB);
        thumbnails.set(lib.poses[i], out.toDataURL("image/png"));
      }),
    );
  }

  function button(text, label, onClick) {
    const b = document.createElement("button");
    b.type = "button";
    b.textContent = text;
    b.title = label;
    b.setAttribute("aria-label", label);
    b.addEventListener("click", (e) => {
      e.stopPropagation();
      quiet(onClick);
    });
    return b;
  }

  function quiet(f) {
    try {
      f();
    } catch {
      // Shown in the page already.
    }
  }

  /** Rebuilds the strip from the wasm's library. */
  function render() {
    let lib;
    try {
      lib = state();
    } catch {
      return;
    }
    drawThumbnails(lib);
    $("library-name").placeholder = lib.defaultName;
    if (selected >= lib.names.length) selected = lib.names.length - 1;
    strip.replaceChildren();
    lib.names.forEach((name, i) => {
      const item = document.createElement("li");
      item.className = "expression";
      item.dataset.index = String(i);
      item.classList.toggle("selected", i === selected);
      const apply = document.createElement("button");
      apply.type = "button";
      apply.className = "apply";
      apply.title = `Apply “${name}” (one undo step)`;
      const img = document.createElement("img");
      img.alt = "";
      img.draggable = false;
      img.width = 76;
      img.height = 76;
      const url = thumbnails.get(lib.poses[i]);
      if (url) img.src = url;
      const label = document.createElement("span");
      label.className = "name";
      label.textContent = name;
      apply.append(img, label);
      apply.addEventListener("click", () => quiet(() => fatpad.applyExpression(i)));
      apply.addEventListener("pointerdown", (e) => startDrag(e, apply, item, i));
      const tools = document.createElement("div");
      tools.className = "tools";
      tools.append(
        button("◀", `Move “${name}” left`, () => fatpad.moveExpression(i, Math.max(0, i - 1))),
        button("✎", `Rename “${name}”`, () => startRename(item, i, name)),
        button("✕", `Delete “${name}”`, () => fatpad.deleteExpression(i)),
        button("▶", `Move “${name}” right`, () => fatpad.moveExpression(i, i + 1)),
      );
      item.append(apply, tools);
      strip.append(item);
    });
    // The blend row: which expression the slider layers on the pose.
    const which = $("library-blend-which");
    which.replaceChildren(
      ...lib.names.map((name, i) => {
        const option = document.createElement("option");
        option.value = String(i);
        option.textContent = name;
        return option;
      }),
    );
    $("library-blend").hidden = lib.names.length === 0;
    if (selected < 0 && lib.names.length > 0) selected = 0;
    if (selected >= 0) which.value = String(selected);
  }

  /** The position an expression dragged to `x` (client px) takes among the others. */
  function dropIndex(x, dragged) {
    let to = 0;
    for (const other of strip.children) {
      if (other === dragged) continue;
      const r = other.getBoundingClientRect();
      if (r.left + r.width / 2 < x) to++;
    }
    return to;
  }

  /** A press on a thumbnail: a tap applies it (the click); a drag along the strip moves it. */
  function startDrag(e, apply, item, from) {
    if (e.pointerType === "mouse" && e.button !== 0) return;
    const touch = e.pointerType === "touch";
    const drag = { id: e.pointerId, x0: e.clientX, y0: e.clientY, on: false, to: from };
    let timer = null;
    const begin = () => {
      drag.on = true;
      item.classList.add("dragging");
      try {
        apply.setPointerCapture(drag.id);
      } catch {
        // The pointer is gone already; the up event ends the drag.
      }
    };
    const stop = () => {
      clearTimeout(timer);
      window.removeEventListener("pointermove", move);
      window.removeEventListener("pointerup", up);
      window.removeEventListener("pointercancel", up);
      window.removeEventListener("touchmove", holdStill);
    };
    const move = (ev) => {
      if (ev.pointerId !== drag.id) return;
      const dx = ev.clientX - drag.x0;
      if (!drag.on) {
        if (Math.hypot(dx, ev.clientY - drag.y0) <= DRAG_SLOP_PX) return;
        if (touch) return stop(); // a swipe: the strip scrolls
        begin();
      }
      item.style.transform = `translateX(${dx}px)`;
      drag.to = dropIndex(ev.clientX, item);
    };
    // Once a touch drags, the strip must not scroll under it.
    const holdStill = (ev) => {
      if (drag.on && ev.cancelable) ev.preventDefault();
    };
    const up = (ev) => {
      if (ev.pointerId !== drag.id) return;
      stop();
      if (!drag.on) return;
      item.classList.remove("dragging");
      item.style.transform = "";
      // The click that ends a drag does not apply the expression.
      const swallow = (c) => {
        c.stopPropagation();
        c.preventDefault();
      };
      window.addEventListener("click", swallow, { capture: true, once: true });
      setTimeout(() => window.removeEventListener("click", swallow, { capture: true }), 100);
      if (ev.type === "pointerup" && drag.to !== from) quiet(() => fatpad.moveExpression(from, drag.to));
    };
    if (touch) timer = setTimeout(begin, DRAG_HOLD_MS);
    window.addEventListener("pointermove", move);
    window.addEventListener("pointerup", up);
    window.addEventListener("pointercancel", up);
    window.addEventListener("touchmove", holdStill, { passive: false });
  }

  function startRename(item, i, name) {
    const input = document.createElement("input");
    input.type = "text";
    input.value = name;
    input.maxLength = 64;
    input.className = "rename";
    input.setAttribute("aria-label", "New name");
    const label = item.querySelector(".name");
    label.replaceWith(input);
    input.focus();
    input.select();
    let done = false;
    const finish = (keep) => {
      if (done) return;
      done = true;
      if (keep && input.value.trim() !== name) {
        quiet(() => fatpad.renameExpression(i, input.value));
      }
      render();
    };
    input.addEventListener("keydown", (e) => {
      if (e.key === "Enter") finish(true);
      if (e.key === "Escape") finish(false);
    });
    input.addEventListener("blur", () => finish(true));
    // Taps in the field must not apply the expression.
    input.addEventListener("click", (e) => e.stopPropagation());
  }

  const changed = (value) => {
    render();
    after();
    return value;
  };

  Object.assign(fatpad, {
    /** `{ names, poses (pose JSON each), defaultName, blending }`. */
    library: () => state(),
    /** Saves the current pose under `name` (default: "Expression N"); returns its position. */
    saveExpression: (name) => {
      const index = call((h) => h.library_save(String(name ?? state().defaultName)));
      selected = index;
      say("");
      return changed(index);
    },
    /** Applies a saved expression (by position or name) as one undo step. */
    applyExpression: (which) => {
      const i = typeof which === "number" ? which : state().names.indexOf(String(which));
      selected = i;
      return changed(call((h) => h.library_apply(i)));
    },
    renameExpression: (i, name) => changed(call((h) => h.library_rename(i, String(name)))),
    deleteExpression: (i) => {
      call((h) => h.library_delete(i));
      if (selected === i) selected = -1;
      return changed(undefined);
    },
    moveExpression: (from, to) => {
      call((h) => h.library_move(from, to));
      if (selected === from) selected = Math.min(to, state().names.length - 1);
      return changed(undefined);
    },
    /** One whole blend-slider gesture: expression `i` layered on the pose at `intensity`
     * (0 to 1.5) as one undo step. */
    blendExpression: (i, intensity) => {
      call((h) => h.library_begin_blend(i));
      try {
        call((h) => h.library_blend(Number(intensity)));
      } finally {
        call((h) => h.library_end_blend());
      }
      return changed(undefined);
    },
    /** The library file (JSON text, `docs/library-format.md`). */
    libraryJson: () => call((h) => h.library_json()),
    /** Adds the expressions of a library file; resolves with the message shown. Throws (and
     * shows why) on a corrupted file or one for another face; nothing changes then. */
    importLibrary: (text) => {
      const note = call((h) => h.library_import(String(text)));
      say(note);
      return changed(note);
    },
    /** The face with every saved expression as a named morph target and animation (.glb
     * bytes), written in the worker. */
    exportLibraryGlb: async () => {
      const client = await worker();
      return client.libraryGlb(call((h) => h.library_json()));
    },
    /** ARKit weights of the current pose, fitted in the worker: `{ weights: { NAME: w },
     * residual_rms_mm, residual_max_mm, pose_rms_mm }`. */
    arkitWeights: async () => {
      const client = await worker();
      return client.arkitWeights(call((h) => h.pose_json()));
    },
  });

  // ---- the panel ----

  $("library-toggle").addEventListener("click", () => {
    panel.hidden = !panel.hidden;
    $("library-toggle").setAttribute("aria-pressed", String(!panel.hidden));
    if (!panel.hidden) render();
  });
  $("library-save").addEventListener("click", () => {
    const input = $("library-name");
    quiet(() => {
      fatpad.saveExpression(input.value.trim() || state().defaultName);
      input.value = "";
    });
  });
  $("library-name").addEventListener("keydown", (e) => {
    if (e.key === "Enter") $("library-save").click();
  });

  // The blend slider: press → begin, move → blend, release → one undo step. Keyboard changes
  // (no press) begin on the first input and end on `change`.
  const slider = $("library-intensity");
  $("library-blend-which").addEventListener("change", () => {
    selected = Number($("library-blend-which").value);
    render();
  });
  let blending = false;
  const showIntensity = () => {
    $("library-intensity-value").textContent = `${slider.value} %`;
  };
  const begin = () => {
    if (blending || selected < 0) return;
    quiet(() => {
      call((h) => h.library_begin_blend(selected));
      blending = true;
    });
  };
  const end = () => {
    if (!blending) return;
    blending = false;
    quiet(() => call((h) => h.library_end_blend()));
    slider.value = "0";
    showIntensity();
    after();
  };
  slider.addEventListener("pointerdown", begin);
  slider.addEventListener("input", () => {
    begin();
    showIntensity();
    if (blending) quiet(() => call((h) => h.library_blend(Number(slider.value) / 100)));
  });
  slider.addEventListener("change", end);
  slider.addEventListener("pointerup", end);
  slider.addEventListener("pointercancel", end);

  pickFile("library-import", "library-file", async (file) => {
    const text = file.size > 4 << 20 ? "" : await file.text();
    quiet(() => fatpad.importLibrary(text));
  });
  $("library-export").addEventListener("click", () => {
    quiet(() => download(fatpad.libraryJson() + "\n", "pose-library.json", "application/json"));
  });
  $("export-library-glb").addEventListener("click", () => {
    fatpad
      .exportLibraryGlb()
      .then((bytes) => download(bytes, "pose-library.glb", "model/gltf-binary"))
      .catch((e) => fail(`Could not export the library: ${e?.message ?? e}`));
  });
  $("export-arkit").addEventListener("click", () => {
    fatpad
      .arkitWeights()
      .then((w) => download(JSON.stringify(w, null, 2) + "\n", "arkit-weights.json", "application/json"))
      .catch((e) => fail(`Could not compute the ARKit weights: ${e?.message ?? e}`));
  });

  // Another model: another library (restored by the wasm from its autosave).
  document.addEventListener("fatpad:model-opened", () => {
    selected = -1;
    say("");
    render();
  });
  fatpad.ready.then(render, () => {});
}
