#!/usr/bin/env python3
"""Writes public/templates/hm08/landmarks.json: the named facial landmarks of the
default face, each a welded vertex (and its base.obj vertex), picked by geometric
rules on the rest head (metres, +Y up, facing +Z, +X the face's left).

Usage: make_landmarks.py [FACE.glb] [HEAD.json] [-o OUT.json]   (standard library only)

Deterministic: same inputs, same bytes. See docs/landmarks.md.
"""

import json
import os
import struct
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.normpath(os.path.join(HERE, "..", ".."))


def read_positions(glb_path, count):
    b = open(glb_path, "rb").read()
    jl = struct.unpack("<I", b[12:16])[0]
    js = json.loads(b[20 : 20 + jl])
    bin_off = 20 + jl + 8
    prim = js["meshes"][0]["primitives"][0]
    acc = js["accessors"][prim["attributes"]["POSITION"]]
    bv = js["bufferViews"][acc["bufferView"]]
    off = bin_off + bv.get("byteOffset", 0) + acc.get("byteOffset", 0)
    stride = bv.get("byteStride", 12)
    pos = [struct.unpack("<3f", b[off + stride * i : off + stride * i + 12]) for i in range(acc["count"])]
    return pos[:count]  # render vertex i = welded vertex i for i < welded count


def main(argv):
    face = os.path.join(ROOT, "public/face.glb")
    head = os.path.join(ROOT, "public/templates/hm08/head.json")
    out = os.path.join(ROOT, "public/templates/hm08/landmarks.json")
    rest = []
    i = 0
    while i < len(argv):
        if argv[i] == "-o":
            out = argv[i + 1]
            i += 2
        else:
            rest.append(argv[i])
            i += 1
    if rest:
        face = rest[0]
    if len(rest) > 1:
        head = rest[1]
    h = json.load(open(head))
    base = h["base_vertices"]
    n = len(base)
    P = read_positions(face, n)
    welded_of_base = {bv: w for w, bv in enumerate(base)}
    loops = {}
    for name, vs in h["boundary_loops"].items():
        loops[name] = [welded_of_base[v] for v in vs]

    def centre(vs):
        return [sum(P[v][k] for v in vs) / len(vs) for k in range(3)]

    def pick(cands, key):
        cands = list(cands)
        if not cands:
            raise SystemExit("no candidate vertex for a landmark rule")
        return max(cands, key=key)

    front = [v for v in range(n) if P[v][2] > 0.06]
    mid = [v for v in front if abs(P[v][0]) < 1e-6]
    lm = {}
    for side, sx in (("Left", 1.0), ("Right", -1.0)):
        eye = loops["eye.L" if sx > 0 else "eye.R"]
        # Eye corners: the eyelid rim's extreme points across the face.
        lm["eyeOuter" + side] = pick(eye, lambda v: sx * P[v][0])
        lm["eyeInner" + side] = pick(eye, lambda v: -sx * P[v][0])
        ec = centre(eye)
        # Brow: the most forward vertex above the eye centre, 1–3.5 cm up.
        lm["brow" + side] = pick(
            (v for v in front if abs(P[v][0] - ec[0]) < 0.008 and ec[1] + 0.01 < P[v][1] < ec[1] + 0.035),
            lambda v: P[v][2] - 2.0 * abs(P[v][0] - ec[0]),
        )
        mouth = loops["mouth"]
        lm["mouthCorner" + side] = pick(mouth, lambda v: sx * P[v][0])
        # Ear top: the highest vertex of the ear's outer part (2 cm clear of the skull's side).
        lm["earTop" + side] = pick((v for v in range(n) if sx * P[v][0] > 0.08), lambda v: P[v][1])
    tip = pick(mid, lambda v: P[v][2])
    lm["noseTip"] = tip
    tipy, tipz = P[tip][1], P[tip][2]
    for side, sx in (("Left", 1.0), ("Right", -1.0)):
        # Nose wing (alare): the most lateral vertex at most 2 cm behind the tip, 0.5-1.5 cm below it.
        lm["alar" + side] = pick(
            (v for v in front if tipy - 0.015 < P[v][1] < tipy - 0.005 and P[v][2] > tipz - 0.02),
            lambda v: sx * P[v][0],
        )
    eyey = centre(loops["eye.L"])[1]
    lm["nasion"] = pick((v for v in mid if eyey - 0.005 < P[v][1] < eyey + 0.02), lambda v: -P[v][2])
    my = centre(loops["mouth"])[1]
    lm["upperLip"] = pick((v for v in mid if my < P[v][1] < my + 0.012), lambda v: P[v][2])
    lm["lowerLip"] = pick((v for v in mid if my - 0.015 < P[v][1] < my), lambda v: P[v][2])
    lm["chin"] = pick((v for v in mid if P[v][1] < my - 0.025), lambda v: P[v][2])
    order = [
        "browLeft", "browRight", "nasion",
        "eyeOuterLeft", "eyeInnerLeft", "eyeInnerRight", "eyeOuterRight",
        "noseTip", "alarLeft", "alarRight",
        "mouthCornerLeft", "mouthCornerRight", "upperLip", "lowerLip", "chin",
        "earTopLeft", "earTopRight",
    ]
    # Twins mirror each other exactly (HM08 is symmetric): check.
    for name in order:
        if name.endswith("Left"):
            a, b = P[lm[name]], P[lm[name[:-4] + "Right"]]
            if abs(a[0] + b[0]) > 1e-6 or abs(a[1] - b[1]) > 1e-6 or abs(a[2] - b[2]) > 1e-6:
                raise SystemExit(f"{name} and its twin are not mirror images: {a} {b}")
    doc = {
        "template": "HM08 default face (public/face.glb)",
        "format": "name -> welded vertex of the default face and its base.obj vertex; see docs/landmarks.md",
        "landmarks": [
            {"name": k, "vertex": lm[k], "baseVertex": base[lm[k]], "position": [round(c, 6) for c in P[lm[k]]]}
            for k in order
        ],
    }
    with open(out, "w") as f:  # one landmark per line
        f.write("{\n")
        f.write(f' "template": {json.dumps(doc["template"])},\n "format": {json.dumps(doc["format"])},\n')
        f.write(' "landmarks": [\n')
        f.write(",\n".join("  " + json.dumps(l) for l in doc["landmarks"]))
        f.write("\n ]\n}\n")
    for k in order:
        print(f"{k:18s} {lm[k]:5d} {P[lm[k]]}")


if __name__ == "__main__":
    main(sys.argv[1:])
