#!/usr/bin/env bash
# Makes public/portfolio.glb, the example portfolio page's file (web/portfolio.html): the
# default face's rig with three saved expressions — smile, surprise, sadness — each the Fat Pad
# pose that `fatpad fit` finds for a mix of the face's ARKit units (`fatpad expression`),
# exported with `fatpad library` (a morph target, an animation and the pose library in the
# mesh's extras per expression). Rerun after public/rig.glb changes.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/../.."
FATPAD=${FATPAD:-target/release/fatpad}
# The fit's Tikhonov weight on the offsets (`fatpad fit --tikhonov`). fit's default, 1e-3, chases
# the unit's last tenth of a millimetre with cage moves that leave lumps at the lips (a pointed
# lower lip in "surprise", jagged corners in "sadness"); 1e-2 keeps them smooth (looked at side
# by side with 3e-2, which flattens the smile). The sadness mix keeps the frown at 0.7 with a
# little mouthShrugLower for the same reason; cheekSquint on the smile left bumps on the cheeks.
TIKHONOV=${TIKHONOV:-1e-2}
[ -x "$FATPAD" ] || cargo build --release -p fatpad-cli
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

fit() {
  local name=$1
  shift
  local units=()
  for u in "$@"; do
    case "$u" in *=*) units+=(--unit "$u") ;; *) units+=(--combination "$u") ;; esac
  done
  "$FATPAD" expression public/rig.glb "${units[@]}" -o "$tmp/$name.obj" >/dev/null
  "$FATPAD" fit public/rig.glb --target "$tmp/$name.obj" --tikhonov "$TIKHONOV" --json >"$tmp/$name.fit.json"
}

fit smile mouthSmileLeft=1 mouthSmileRight=1
fit surprise browInnerUp=1 browOuterUpLeft=1 browOuterUpRight=1 eyeWideLeft=0.6 eyeWideRight=0.6 jawOpen=0.3
fit sadness browInnerUp=1 browDownLeft=0.3 browDownRight=0.3 mouthFrownLeft=0.7 mouthFrownRight=0.7 mouthShrugLower=0.3

# The library file. Its rig identity names the rig's handles (all of them move in the surprise
# fit) with no fingerprint of its own, so `fatpad library` applies it by handle name and writes
# the rig's own identity into the .glb.
"$FATPAD" inspect public/rig.glb --json >"$tmp/inspect.json"
python3 - "$tmp" <<'PY'
import json, sys
tmp = sys.argv[1]
fits = {n: json.load(open(f"{tmp}/{n}.fit.json")) for n in ("smile", "surprise", "sadness")}
inspect = json.load(open(f"{tmp}/inspect.json"))
handles = sorted(set().union(*(f["pose"]["handles"].keys() for f in fits.values())))
assert len(handles) == len(inspect["rig"]["handles"]), (len(handles), len(inspect["rig"]["handles"]))
library = {
    "fatpadLibrary": 1,
    "rig": {"handles": handles, "weldedVertices": inspect["welded_vertices"],
            "triangles": inspect["welded_triangles"], "fingerprint": "fnv1a64:0000000000000000"},
    "poses": [{"name": n, "handles": f["pose"]["handles"]} for n, f in fits.items()],
}
json.dump(library, open(f"{tmp}/library.json", "w"))
PY
"$FATPAD" library public/rig.glb --library "$tmp/library.json" -o public/portfolio.glb
