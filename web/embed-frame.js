// embed.html's script: sets up its <fatpad-face> from the query string and speaks postMessage
// with the parent page.
//
//   parent → frame  { type: "fatpad:get-pose", id }            → { type: "fatpad:pose", id, pose }
//                   { type: "fatpad:set-pose", id, pose }      → { type: "fatpad:ok", id } or
//                                                                { type: "fatpad:error", id, message }
//   frame → parent  { type: "fatpad:load", backend }
//                   { type: "fatpad:pose-change", pose, source }
//                   { type: "fatpad:error", message }
//
// Origin checks: only messages from the parent window whose origin is allowed are read (the
// `origin` query parameter, comma-separated, else this page's own origin); replies and events
// go to the allowed origin only (to the first one until the parent has spoken), never to "*".

import "./fatpad-face.js";

const params = new URLSearchParams(location.search);
const face = document.getElementById("face");
const allowed = (params.get("origin") ?? location.origin)
  .split(",")
  .map((o) => o.trim())
  .filter((o) => o && o !== "*" && o !== "null");
/** The origin replies go to: the parent's where the browser says it (ancestorOrigins) and it is
 * allowed, else the first allowed one; null when the parent is known not to be allowed (then
 * nothing is sent, not even events). */
const ancestor = location.ancestorOrigins?.[0];
let parentOrigin = ancestor ? (allowed.includes(ancestor) ? ancestor : null) : allowed[0] ?? location.origin;

for (const name of ["src", "pose", "expression", "camera-orbit", "poster", "backend"]) {
  const value = params.get(name);
  if (value !== null) face.setAttribute(name, value);
}
if (params.get("interactive") === "1" || params.get("interactive") === "true") face.setAttribute("interactive", "");
if (!params.get("src")) face.setAttribute("src", "public/rig.glb");

function post(message) {
  if (window.parent === window || !parentOrigin) return;
  try {
    window.parent.postMessage(message, parentOrigin);
  } catch {
    // A parent of another origin than the allowed one: nothing is sent.
  }
}

face.addEventListener("load", (e) => post({ type: "fatpad:load", backend: e.detail?.backend }));
face.addEventListener("error", (e) => post({ type: "fatpad:error", message: e.detail?.message }));
face.addEventListener("pose-change", (e) => post({ type: "fatpad:pose-change", pose: e.detail.pose, source: e.detail.source }));

window.addEventListener("message", (event) => {
  if (event.source !== window.parent || window.parent === window) return;
  if (!allowed.includes(event.origin)) return;
  parentOrigin = event.origin;
  const { type, id, pose } = event.data ?? {};
  if (type === "fatpad:get-pose") {
    post({ type: "fatpad:pose", id, pose: face.getPose() });
  } else if (type === "fatpad:set-pose") {
    let taken = false;
    let message = "";
    const onError = (e) => {
      message = e.detail?.message ?? "";
    };
    face.addEventListener("error", onError, { once: true });
    taken = face.setPose(pose ?? {});
    face.removeEventListener("error", onError);
    post(taken ? { type: "fatpad:ok", id } : { type: "fatpad:error", id, message });
  }
});
