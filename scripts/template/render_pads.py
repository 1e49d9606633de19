#!/usr/bin/env python3
"""Renders the fat pad map of a template on the rest HM08 head to a PNG.

Each pad has its own colour; a vertex in several pads shows their mixed colour,
lightened, so the overlaps read as pale seams; vertices in no pad are grey.
Handles are black dots (midline handles white), movable borders red dots.

Usage: render_pads.py [FATPADS.json] [OUT.png] [--chart]   (numpy + matplotlib)
  --chart adds the (u, y) face chart of public/templates/hm08/rules.json with the rule
  polygons (for editing rules). An optional picture: the template itself is made by
  `fatpad template generate` (docs/template.md).
"""

import colorsys
import json
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import PolyCollection  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.normpath(os.path.join(HERE, "..", ".."))
N_BASE = 19158


class Head:
    """The rest HM08 head for drawing: base.obj (cm) cut by head.json, the rules' face chart."""

    def __init__(self, anny_dir, head_json, axis_cm):
        pos, faces = [], []
        with open(os.path.join(anny_dir, "anny/data/mpfb2/3dobjs/base.obj")) as f:
            for line in f:
                if line.startswith("v "):
                    pos.append([float(t) for t in line.split()[1:4]])
                elif line.startswith("f "):
                    faces.append([int(t.split("/")[0]) - 1 for t in line.split()[1:]])
        pos = np.array(pos) * 10.0
        head = json.load(open(head_json))
        self.vertices = list(head["base_vertices"])
        self.tris = np.array([t for fi in head["base_faces"] for q in [faces[fi]] for t in ((q[0], q[1], q[2]), (q[0], q[2], q[3]))])
        n = np.zeros_like(pos)
        t = pos[self.tris]
        fn = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
        for k in range(3):
            np.add.at(n, self.tris[:, k], fn)
        self.normal = n / (np.linalg.norm(n, axis=1, keepdims=True) + 1e-30)
        loops = head["boundary_loops"]
        origin = (pos[loops["eye.L"]].mean(0) + pos[loops["eye.R"]].mean(0)) / 2
        self.local = pos - origin
        self.u = axis_cm * np.arctan2(self.local[:, 0], self.local[:, 2] + axis_cm)
        self.y = self.local[:, 1]

    def left(self, v):
        return self.local[v, 0] >= -1e-9


PALETTE = {  # neighbours get far-apart colours
    "foreheadCentral": "#8fd14f", "foreheadMiddle": "#c17fe0", "lateralTemporalCheek": "#5b6ee1",
    "brow": "#e0453a", "upperEyelid": "#3cbf5a", "lowerEyelid": "#f2c12e", "lateralOrbital": "#f08a24",
    "nasalDorsum": "#a845c9", "noseTip": "#ff7f50", "nostril": "#1f77b4", "medialCheek": "#4fc3d9",
    "middleCheek": "#e8e04a", "nasolabial": "#d94f8a", "upperLip": "#c2185b", "lowerLip": "#ff9db8",
    "chin": "#3f51b5", "jowl": "#26a69a",
}


def pad_colours(pads):
    cols = {}
    for p in pads:
        base = p["name"].split(".")[0]
        c = np.array(matplotlib.colors.to_rgb(PALETTE.get(base, "#999999")))
        cols[p["name"]] = c * 0.85 if p["side"] == "R" else c
    return cols


def main():
    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    chart = "--chart" in sys.argv
    tpl = args[0] if args else os.path.join(ROOT, "public", "templates", "hm08", "fatpads.json")
    out = args[1] if len(args) > 1 else "/tmp/fatpad-pads.png"
    rules = json.load(open(os.path.join(ROOT, "public", "templates", "hm08", "rules.json")))
    head = Head(os.environ.get("FATPAD_ANNY_DIR", os.path.join(ROOT, "target", "anny-0.6.2")),
                os.path.join(ROOT, "public", "templates", "hm08", "head.json"), rules["chartAxisCm"])
    doc = json.load(open(tpl))
    pads = doc["pads"]
    col = pad_colours(pads)
    acc = np.zeros((N_BASE, 3))
    cnt = np.zeros(N_BASE)
    for p in pads:
        for v in p["vertices"]:
            acc[v] += col[p["name"]]
            cnt[v] += 1
    vc = np.full((N_BASE, 3), 0.62)
    m = cnt > 0
    vc[m] = acc[m] / cnt[m, None]
    over = cnt > 1
    vc[over] = vc[over] * 0.75 + 0.25
    P = head.local
    T = head.tris
    hv = [(h["vertex"], h["twin"] == h["name"]) for p in pads for h in p["handles"]]
    mov = sorted({v for p in pads for v in p["movableBorder"]})

    def rot_y(deg):
        a = np.radians(deg)
        return np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])

    views = [("front", rot_y(0)), ("3/4 (left side)", rot_y(-40))]
    n = len(views) + (1 if chart else 0)
    fig, axes = plt.subplots(1, n, figsize=(4.6 * n, 5.6))
    light = np.array([0.2, 0.4, 1.0]) / np.linalg.norm([0.2, 0.4, 1.0])
    for ax, (name, R) in zip(axes, views):
        Q = P @ R.T
        tri = Q[T]
        fn = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        fn /= np.linalg.norm(fn, axis=1, keepdims=True) + 1e-30
        shade = np.clip(fn @ light, 0, 1) * 0.55 + 0.45
        order = np.argsort(tri[:, :, 2].mean(1))
        order = order[fn[order, 2] > 0]
        # paint each triangle as three corner quads (corner, edge midpoints, centroid), each in its
        # vertex's colour, so the map reads per vertex like a painted vertex set
        t = tri[order][:, :, :2]
        cen = t.mean(1)
        quads, cols = [], []
        for k in range(3):
            a, b, c_ = t[:, k], t[:, (k + 1) % 3], t[:, (k + 2) % 3]
            quads.append(np.stack([a, (a + b) / 2, cen, (a + c_) / 2], 1))
            cols.append(np.clip(vc[T[order, k]] * shade[order, None], 0, 1))
        quads = np.stack(quads, 1).reshape(-1, 4, 2)
        cols = np.stack(cols, 1).reshape(-1, 3)
        ax.add_collection(PolyCollection(quads, facecolors=cols, edgecolors=cols, linewidths=0.2))
        nz = head.normal @ R.T
        vis = lambda v: nz[v, 2] > 0.05  # noqa: E731
        mv = [v for v in mov if vis(v)]
        ax.scatter(Q[mv, 0], Q[mv, 1], s=3, c="red", zorder=3, linewidths=0)
        for v, mid in hv:
            if vis(v):
                ax.scatter(Q[v, 0], Q[v, 1], s=14, c="white" if mid else "black", edgecolors="black", linewidths=0.6, zorder=4)
        ax.set_aspect("equal")
        ax.set_xlim(Q[head.vertices, 0].min() - 0.5, Q[head.vertices, 0].max() + 0.5)
        ax.set_ylim(-13.5, 12.5)
        ax.set_axis_off()
        ax.set_title(name, fontsize=10)
    if chart:
        ax = axes[-1]
        C = np.stack([head.u, head.y], 1)
        keep = np.all(P[T][:, :, 2] > -11, 1) & np.all(head.u[T] > -0.5, 1) & np.all(head.u[T] < 12, 1)
        ax.add_collection(PolyCollection(C[T[keep]], facecolors=vc[T[keep]].mean(1), edgecolors="k", linewidths=0.1))
        for p in rules["pads"]:
            poly = np.array(p["poly"] + [p["poly"][0]])
            ax.plot(poly[:, 0], poly[:, 1], "-", lw=0.6, color="k")
            c = np.array(p["poly"]).mean(0)
            ax.text(c[0], c[1], p["name"], fontsize=4, ha="center")
        for v, mid in hv:
            if head.left(v):
                ax.scatter(C[v, 0], C[v, 1], s=8, c="black", zorder=4)
        ax.set_aspect("equal")
        ax.set_xlim(-0.5, 11)
        ax.set_ylim(-14, 9)
        ax.set_title("chart (u, y) cm, rules.json polygons", fontsize=9)
        ax.tick_params(labelsize=6)
    fig.suptitle(f"HM08 fat pads: {len(pads)} pads, {len(hv)} handles (dots; white on the midline),\n"
                 "movable borders red, overlaps pale, grey = static", fontsize=9)
    fig.tight_layout(rect=(0, 0, 1, 0.93))
    fig.savefig(out, dpi=int(os.environ.get("DPI", "90")))
    print(out)


if __name__ == "__main__":
    main()
