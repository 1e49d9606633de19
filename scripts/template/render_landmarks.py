#!/usr/bin/env python3
"""Renders where each named landmark of public/templates/hm08/landmarks.json belongs,
on the default face (front and three-quarter views), to a PNG: docs/landmarks.png.

Usage: render_landmarks.py [LANDMARKS.json] [OUT.png]   (numpy + matplotlib)
  python3 -m venv /tmp/venv-tpl && /tmp/venv-tpl/bin/pip install numpy matplotlib
  /tmp/venv-tpl/bin/python scripts/template/render_landmarks.py
"""

import json
import os
import struct
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import PolyCollection  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.normpath(os.path.join(HERE, "..", ".."))


def read_face(path):
    """Welded positions (cm) and triangles of the default face (render vertex i < 3260 is
    welded vertex i; seam copies are welded back by position)."""
    b = open(path, "rb").read()
    jl = struct.unpack("<I", b[12:16])[0]
    js = json.loads(b[20 : 20 + jl])
    bin_off = 20 + jl + 8
    prim = js["meshes"][0]["primitives"][0]

    def acc(i, fmt, comps):
        a = js["accessors"][i]
        bv = js["bufferViews"][a["bufferView"]]
        off = bin_off + bv.get("byteOffset", 0) + a.get("byteOffset", 0)
        size = struct.calcsize("<" + fmt)
        return np.frombuffer(b[off : off + size * comps * a["count"]], dtype="<" + fmt).reshape(a["count"], comps)

    P = acc(prim["attributes"]["POSITION"], "f", 3).astype(float) * 100.0
    T = acc(prim["indices"], "I", 1).reshape(-1, 3)
    key = {}
    weld = np.zeros(len(P), dtype=int)
    for i, p in enumerate(P):
        weld[i] = key.setdefault(tuple(p), len(key))
    W = np.zeros((len(key), 3))
    W[weld] = P
    return W, weld[T]


def main():
    args = sys.argv[1:]
    lm_path = args[0] if args else os.path.join(ROOT, "public", "templates", "hm08", "landmarks.json")
    out = args[1] if len(args) > 1 else os.path.join(ROOT, "docs", "landmarks.png")
    P, T = read_face(os.path.join(ROOT, "public", "face.glb"))
    lms = json.load(open(lm_path))["landmarks"]
    centre = np.array([0.0, 72.0, 6.0])
    P = P - centre
    vn = np.zeros_like(P)
    fn_all = np.cross(P[T[:, 1]] - P[T[:, 0]], P[T[:, 2]] - P[T[:, 0]])
    for k in range(3):
        np.add.at(vn, T[:, k], fn_all)
    vn /= np.linalg.norm(vn, axis=1, keepdims=True) + 1e-30

    def rot_y(deg):
        a = np.radians(deg)
        return np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])

    views = [("front", rot_y(0)), ("three-quarter (face's left)", rot_y(-50))]
    fig, axes = plt.subplots(1, 2, figsize=(11, 6.6))
    light = np.array([0.2, 0.4, 1.0]) / np.linalg.norm([0.2, 0.4, 1.0])
    for ax, (name, R) in zip(axes, views):
        Q = P @ R.T
        tri = Q[T]
        fn = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        fn /= np.linalg.norm(fn, axis=1, keepdims=True) + 1e-30
        shade = np.clip(fn @ light, 0, 1) * 0.55 + 0.4
        order = np.argsort(tri[:, :, 2].mean(1))
        order = order[fn[order, 2] > 0]
        skin = np.array([0.93, 0.80, 0.70])
        cols = np.clip(skin[None, :] * shade[order, None], 0, 1)
        ax.add_collection(PolyCollection(tri[order][:, :, :2], facecolors=cols, edgecolors=cols, linewidths=0.2))
        nz = vn @ R.T
        # Visible: facing the viewer, or on an opening's rim (eye and mouth corners,
        # whose normals lean into the hole). Labels go in two columns beside the face,
        # spread vertically so none overlap.
        front = name == "front"
        shown = [
            l for l in lms
            if nz[l["vertex"], 2] > -0.35 and ("ear" not in l["name"] if front else not l["name"].endswith("Right"))
        ]
        sides = {-1: [], 1: []}
        for l in shown:
            x = Q[l["vertex"], 0]
            if front:
                side = 1 if x > 0.3 or (abs(x) <= 0.3 and l["name"] in ("nasion", "upperLip", "chin")) else -1
            else:
                side = 1 if "ear" in l["name"] else -1
            sides[side].append(l)
        for side, items in sides.items():
            items.sort(key=lambda l: -Q[l["vertex"], 1])
            ys = []
            for l in items:
                y = Q[l["vertex"], 1]
                if ys and y > ys[-1] - 1.5:
                    y = ys[-1] - 1.5
                ys.append(y)
            for l, ly in zip(items, ys):
                v = l["vertex"]
                x, y = Q[v, 0], Q[v, 1]
                ax.scatter([x], [y], s=36, c="#d62728", edgecolors="white", linewidths=1.0, zorder=4)
                lx = 11.0 * side
                ax.annotate(
                    l["name"], (x, y), xytext=(lx, ly), fontsize=7.5, ha="left" if side > 0 else "right",
                    va="center", zorder=5, arrowprops=dict(arrowstyle="-", color="#333333", lw=0.5),
                )
        ax.set_aspect("equal")
        ax.set_xlim(-17, 17)
        ax.set_ylim(-13.5, 14)
        ax.set_axis_off()
        ax.set_title(name, fontsize=10)
    fig.suptitle(
        f"Landmarks of the default face ({len(lms)}; 'Left' is the face's own left)", fontsize=11)
    fig.tight_layout(rect=(0, 0, 1, 0.95))
    fig.savefig(out, dpi=int(os.environ.get("DPI", "100")))
    print(out)


if __name__ == "__main__":
    main()
