#!/usr/bin/env python3
"""Writes the hand-made hostile inputs of issue 12 into tests/fuzz-corpus/ (the
regression corpus that `cargo test` replays and `scripts/fuzz` starts from).
Found crashes, hangs and over-budget inputs are added there by scripts/fuzz."""

import json
import os
import struct

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "tests", "fuzz-corpus")


def put(target, name, data):
    d = os.path.join(ROOT, target)
    os.makedirs(d, exist_ok=True)
    with open(os.path.join(d, name), "wb") as f:
        f.write(data if isinstance(data, bytes) else data.encode())


def glb(doc, bin_=None):
    j = json.dumps(doc).encode()
    j += b" " * (-len(j) % 4)
    body = struct.pack("<II", len(j), 0x4E4F534A) + j
    if bin_ is not None:
        bin_ += b"\0" * (-len(bin_) % 4)
        body += struct.pack("<II", len(bin_), 0x004E4942) + bin_
    return b"glTF" + struct.pack("<II", 2, 12 + len(body)) + body


def grid(scale):
    v = "".join(f"v {i * scale:e} {j * scale:e} 0\n" for j in range(3) for i in range(3))
    return v + "f 1 2 5\nf 1 5 4\nf 2 3 6\nf 2 6 5\nf 4 5 8\nf 4 8 7\nf 5 6 9\nf 5 9 8\n"


# mesh: zero-filled accessors shared by many primitives, traversal URIs, extreme grids.
for prims in (1, 16, 255):
    doc = {"asset": {"version": "2.0"},
           "meshes": [{"primitives": [{"attributes": {"POSITION": 0}}] * prims}],
           "accessors": [{"componentType": 5126, "count": 1 << 24, "type": "VEC3"}]}
    put("mesh", f"zero-filled-shared-{prims}.glb", glb(doc))
tri = struct.pack("<9f", 0, 0, 0, 1, 0, 0, 0, 1, 0)
for i, uri in enumerate(["../../etc/passwd", "%2e%2e/%2e%2e/etc/passwd", "/dev/zero", "file:///etc/passwd"]):
    doc = {"asset": {"version": "2.0"}, "meshes": [{"primitives": [{"attributes": {"POSITION": 0}}]}],
           "accessors": [{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3"}],
           "bufferViews": [{"buffer": 0, "byteLength": 36}], "buffers": [{"byteLength": 36, "uri": uri}]}
    put("mesh", f"uri-{i}.gltf", json.dumps(doc))
for scale in ("1e78", "1e200", "1e-100", "1e80", "1"):
    put("mesh", f"grid-{scale}.obj", grid(float(scale)))
doc = {"asset": {"version": "2.0"}, "meshes": [{"primitives": [{"attributes": {"POSITION": 0}}]}],
       "accessors": [{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3"}],
       "bufferViews": [{"buffer": 0, "byteLength": 36}], "buffers": [{"byteLength": 36}]}
put("mesh", "triangle.glb", glb(doc, tri))
put("mesh", "bad-json.gltf", "{1: 2}")

# rig: small files only (scripts/fuzz also starts the rig target from public/rig.glb;
# the zero-filled rig-extras case is tests/rig.rs's, on its small fixture).
put("rig", "triangle.glb", glb(doc, tri))
put("rig", "no-rig-extras.glb", glb({**doc, "meshes": [{"primitives": [{"attributes": {"POSITION": 0}}],
                                                         "extras": {"fatpad": {"schema": 1, "units": "metres"}}}]}, tri))

# pose JSON
put("pose_json", "huge.json", '{"handles": {"brow.L.outer": [1e308, 1e308, 1e308]}}')
put("pose_json", "small.json", '{"handles": {"brow.L.outer": [0, 0.01, 0], "jaw.center": [0, -0.005, 0.001]}}')
put("pose_json", "escape.json", '{"handles": {"\\u001b[31m\\u0007": [0, 0, 0]}}')
put("pose_json", "nulls.json", '{"handles": {"brow.L.outer": [null, 0, 0]}}')

# template JSON: the committed template, and one with a side label that contradicts its name.
tpl_path = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "public", "templates", "hm08", "fatpads.json")
with open(tpl_path) as f:
    tpl = f.read()
put("template_json", "hm08.json", tpl)
t = json.loads(tpl)
for p in t["pads"]:
    if p["side"] == "L":
        p["side"] = "R"
        break
put("template_json", "side-swapped.json", json.dumps(t))

# bake: a few byte strings (grid sizes, heights, pads).
put("bake", "zeros", bytes(64))
put("bake", "ramp", bytes(range(256)))
put("bake", "ff", b"\xff" * 200)
print("seeds written under", os.path.normpath(ROOT))
