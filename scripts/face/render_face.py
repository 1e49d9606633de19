#!/usr/bin/env python3
"""Renders a face .glb (as written by `fatpad face`) from the front, the side and the back to a PNG.

A look, not a test: flat shading with a painter's sort, skin for front faces and
blue for back faces, so holes (eyes, mouth, neck) show as blue through the head.

Usage: render_face.py FACE.glb OUT.png   (needs numpy and matplotlib)
"""

import json
import struct
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import PolyCollection  # noqa: E402


def read_glb(path):
    data = open(path, "rb").read()
    magic, version, length = struct.unpack_from("<III", data, 0)
    assert magic == 0x46546C67 and version == 2 and length == len(data)
    json_len, _ = struct.unpack_from("<II", data, 12)
    doc = json.loads(data[20 : 20 + json_len])
    bin_len, _ = struct.unpack_from("<II", data, 20 + json_len)
    blob = data[28 + json_len : 28 + json_len + bin_len]

    def accessor(i):
        a = doc["accessors"][i]
        v = doc["bufferViews"][a["bufferView"]]
        dtype = {5126: np.float32, 5125: np.uint32}[a["componentType"]]
        width = {"SCALAR": 1, "VEC2": 2, "VEC3": 3}[a["type"]]
        arr = np.frombuffer(blob, dtype, a["count"] * width, v.get("byteOffset", 0) + a.get("byteOffset", 0))
        return arr.reshape(a["count"], width) if width > 1 else arr

    prim = doc["meshes"][0]["primitives"][0]
    return accessor(prim["attributes"]["POSITION"]), accessor(prim["indices"]).reshape(-1, 3)


def render(positions, triangles, out, title):
    fig, axes = plt.subplots(1, 3, figsize=(15, 6))
    light = np.array([0.3, 0.5, 1.0]) / np.linalg.norm([0.3, 0.5, 1.0])
    views = [
        ("front (+Z toward the viewer)", np.eye(3)),
        ("side (+X toward the viewer)", np.array([[0, 0, -1], [0, 1, 0], [1, 0, 0]])),
        ("back", np.diag([-1, 1, -1])),
    ]
    for ax, (name, rotation) in zip(axes, views):
        tri = (positions @ rotation.T)[triangles]
        n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        n /= np.linalg.norm(n, axis=1, keepdims=True) + 1e-30
        shade = np.clip(np.abs(n @ light), 0, 1) * 0.8 + 0.15
        skin = np.stack([shade, shade * 0.8, shade * 0.7], 1)
        inside = np.stack([shade * 0.3 + 0.2, shade * 0.3 + 0.2, shade * 0.9], 1)
        colors = np.clip(np.where((n[:, 2] > 0)[:, None], skin, inside), 0, 1)
        order = np.argsort(tri[:, :, 2].mean(1))
        ax.add_collection(PolyCollection(tri[order][:, :, :2], facecolors=colors[order], edgecolors="none"))
        ax.set_aspect("equal")
        ax.autoscale()
        ax.set_title(name)
        ax.grid(True, alpha=0.3)
    fig.suptitle(title)
    fig.savefig(out, dpi=80)


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    p, t = read_glb(sys.argv[1])
    render(p.astype(float), t, sys.argv[2], f"{sys.argv[1]}: {len(p)} vertices, {len(t)} triangles (metres)")
    print(sys.argv[2])
