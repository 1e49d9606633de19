#!/usr/bin/env python3
"""Writes the HM08 fat pad template, public/templates/hm08/fatpads.json, from anny's data
and the anatomical rules in scripts/template/rules.py; or checks a (hand-edited) one.

Usage:
  make_template.py [--anny-dir DIR] [--head HEAD.json] [-o OUT.json]   # generate + check
  make_template.py --check FATPADS.json [--anny-dir DIR] [--head HEAD.json]

Deterministic: same inputs, same bytes. Needs numpy only. See docs/template.md.
"""

import argparse
import heapq
import json
import math
import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.normpath(os.path.join(HERE, "..", ".."))
sys.path.insert(0, HERE)
import rules  # noqa: E402

BASE_OBJ = "anny/data/mpfb2/3dobjs/base.obj"
MIRROR = "anny/data/mpfb2/mesh_metadata/hm08.mirror"
UNITS = "anny/data/faceunits01/targets/faceunits"
N_BASE = 19158


class TemplateError(Exception):
    pass


def fail(msg):
    raise TemplateError(msg)


# ----------------------------------------------------------------------------- mesh


class Head:
    """The rest HM08 head (base.obj cut by head.json), in cm, indexed by base vertex."""

    def __init__(self, anny_dir, head_json):
        self.anny_dir = anny_dir
        pos, faces = [], []
        with open(os.path.join(anny_dir, BASE_OBJ)) as f:
            for line in f:
                if line.startswith("v "):
                    pos.append([float(t) for t in line.split()[1:4]])
                elif line.startswith("f "):
                    faces.append([int(t.split("/")[0]) - 1 for t in line.split()[1:]])
        self.pos = np.array(pos) * 10.0  # decimetres -> cm
        assert len(self.pos) == N_BASE
        head = json.load(open(head_json))
        self.vertices = list(head["base_vertices"])
        self.vset = set(self.vertices)
        tris = []
        for fi in head["base_faces"]:
            q = faces[fi]
            tris += [(q[0], q[1], q[2]), (q[0], q[2], q[3])]
        self.tris = np.array(tris)
        self.loops = {k: list(v) for k, v in head["boundary_loops"].items()}
        self.boundary = set(v for loop in self.loops.values() for v in loop)
        # adjacency with edge lengths
        self.nbr = {v: set() for v in self.vertices}
        for a, b, c in self.tris:
            for p, q in ((a, b), (b, c), (c, a)):
                self.nbr[p].add(q)
                self.nbr[q].add(p)
        self.nbr = {v: sorted(n) for v, n in self.nbr.items()}
        # normals (area weighted)
        n = np.zeros_like(self.pos)
        t = self.pos[self.tris]
        fn = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
        for k in range(3):
            np.add.at(n, self.tris[:, k], fn)
        self.normal = n / (np.linalg.norm(n, axis=1, keepdims=True) + 1e-30)
        # mirror
        self.mirror = np.arange(N_BASE)
        with open(os.path.join(anny_dir, MIRROR)) as f:
            for line in f:
                a, b, _ = line.split()
                self.mirror[int(a)] = int(b)
        for v in self.vertices:
            if self.mirror[v] not in self.vset:
                fail(f"mirror twin {self.mirror[v]} of head vertex {v} is not a head vertex")
        # face chart
        el, er = self.loops["eye.L"], self.loops["eye.R"]
        self.origin = (self.pos[el].mean(0) + self.pos[er].mean(0)) / 2
        p = self.pos - self.origin
        ax = rules.CHART_AXIS_CM
        self.local = p
        self.u = ax * np.arctan2(p[:, 0], p[:, 2] + ax)
        self.y = p[:, 1]

    def left(self, v):
        """On the left half (x >= 0, midline included)."""
        return self.pos[v, 0] >= -1e-9

    def midline(self, v):
        return self.mirror[v] == v

    def dist(self, a, b):
        return float(np.linalg.norm(self.pos[a] - self.pos[b]))

    def dijkstra(self, sources, allowed=None, limit=math.inf):
        """Graph distance (cm, along edges) from a set of sources; {vertex: (d, source)}."""
        best = {}
        heap = [(0.0, s, s) for s in sorted(sources)]
        heapq.heapify(heap)
        while heap:
            d, v, s = heapq.heappop(heap)
            if v in best or d > limit:
                continue
            best[v] = (d, s)
            for w in self.nbr[v]:
                if w not in best and (allowed is None or w in allowed):
                    heapq.heappush(heap, (d + self.dist(v, w), w, s))
        return best

    def unit_magnitude(self, unit):
        m = np.zeros(N_BASE)
        with open(os.path.join(self.anny_dir, UNITS, unit + ".target")) as f:
            for line in f:
                t = line.split()
                if len(t) == 4:
                    m[int(t[0])] = 10.0 * math.sqrt(sum(float(x) ** 2 for x in t[1:]))
        return m

    def pad_border(self, pad):
        """Vertices of `pad` with a neighbour outside it, or on a hole of the mesh."""
        return {v for v in pad if v in self.boundary or any(w not in pad for w in self.nbr[v])}

    def components(self, verts):
        """Connected pieces of `verts` through triangles with all three corners in it."""
        verts = set(verts)
        adj = {v: set() for v in verts}
        for a, b, c in self.tris:
            if a in verts and b in verts and c in verts:
                for p, q in ((a, b), (b, c), (c, a)):
                    adj[p].add(q)
                    adj[q].add(p)
        seen, comps = set(), []
        for v in sorted(verts):
            if v in seen:
                continue
            stack, comp = [v], []
            seen.add(v)
            while stack:
                x = stack.pop()
                comp.append(x)
                for w in adj[x]:
                    if w not in seen:
                        seen.add(w)
                        stack.append(w)
            comps.append(sorted(comp))
        return comps


def inside(poly, u, y):
    """Even-odd point in polygon."""
    c = False
    n = len(poly)
    for i in range(n):
        (u1, y1), (u2, y2) = poly[i], poly[(i + 1) % n]
        if (y1 > y) != (y2 > y) and u < u1 + (y - y1) * (u2 - u1) / (y2 - y1):
            c = not c
    return c


def loop_halves(head, loop):
    """Upper and lower halves of a hole's loop, split at its extreme-x vertices (both halves hold them)."""
    xs = head.pos[loop, 0]
    i, j = int(np.argmin(xs)), int(np.argmax(xs))
    a, b = min(i, j), max(i, j)
    one = loop[a : b + 1]
    two = loop[b:] + loop[: a + 1]
    if head.pos[one, 1].mean() < head.pos[two, 1].mean():
        one, two = two, one
    return set(one), set(two)


# ------------------------------------------------------------------------- generate


def generate(head):
    V = [v for v in head.vertices]
    left = [v for v in V if head.left(v)]
    # the face region
    neck = head.dijkstra(set(head.loops["neck"]))
    face = set()
    for v in V:
        u = abs(head.u[v])
        if inside(rules.FACE, u, head.y[v]) and neck.get(v, (math.inf,))[0] >= rules.NECK_CLEARANCE_CM:
            face.add(v)
    # hole halves, on the left side (the eye.L loop, the mouth)
    halves = {"eye": loop_halves(head, head.loops["eye.L"]), "mouth": loop_halves(head, head.loops["mouth"])}
    side_of = {}
    for key, (up, low) in halves.items():
        du = head.dijkstra(up - low)
        dl = head.dijkstra(low - up)
        side_of[key] = {v: ("above" if du.get(v, (math.inf,))[0] <= dl.get(v, (math.inf,))[0] else "below") for v in V}
    # nostril pits (left), for the nostril pad's rim
    u0, u1, y0, y1 = rules.NOSTRIL_BOX
    pit = {v for v in left if u0 <= head.u[v] <= u1 and y0 <= head.y[v] <= y1 and head.normal[v, 1] < rules.NOSTRIL_NORMAL_Y}
    pit = set(max(head.components(pit) or [[]], key=len)) if pit else set()
    if not pit:
        fail("no nostril pit found: check NOSTRIL_BOX")

    names = [p["name"] for p in rules.PADS]
    # primary labels on the left half
    label = {}
    for v in left:
        if v not in face:
            continue
        for k, p in enumerate(rules.PADS):
            if p["name"] == "nostril" and v in pit:
                continue
            if "above" in p and side_of[p["above"]][v] != "above":
                continue
            if "below" in p and side_of[p["below"]][v] != "below":
                continue
            if inside(p["poly"], head.u[v], head.y[v]):
                label[v] = k
                break
    for v in pit:
        label[v] = names.index("noseTip")
    lface = {v for v in left if v in face}

    def fill():
        srcs = {v for v in label}
        reach = head.dijkstra(srcs, allowed=lface)
        for v in lface:
            if v not in label and v in reach:
                label[v] = label[reach[v][1]]

    fill()
    # one connected cell per pad: keep the largest piece, refill the rest
    for _ in range(4):
        changed = False
        for k in range(len(names)):
            cell = [v for v in label if label[v] == k]
            if not cell:
                fail(f"pad {names[k]}: its polygon holds no vertex")
            comps = head.components(cell + [int(head.mirror[v]) for v in cell] if rules.PADS[k]["side"] == "M" else cell)
            if len(comps) > 1:
                keep = set(max(comps, key=len))
                for v in cell:
                    if v not in keep:
                        del label[v]
                        changed = True
        if not changed:
            break
        fill()
    # full-face cells (left + mirrored right); a midline vertex is in both an L pad and its R twin
    cells = {}
    for k, p in enumerate(rules.PADS):
        lc = {v for v in label if label[v] == k}
        if p["side"] == "M":
            cells[p["name"]] = lc | {int(head.mirror[v]) for v in lc}
        else:
            cells[p["name"] + ".L"] = lc
    # overlap: grow each cell a few rings inside the face (not into the nostril pit for nostrils)
    pads = {}
    for k, p in enumerate(rules.PADS):
        name = p["name"] if p["side"] == "M" else p["name"] + ".L"
        s = set(cells[name])
        rings = rules.OVERLAP_RINGS + rules.EXTRA_OVERLAP.get(p["name"], 0)
        blocked = pit if p["name"] == "nostril" else set()
        for _ in range(rings):
            s |= {w for v in s for w in head.nbr[v] if w in face and w not in blocked}
        if p["side"] == "M":
            s |= {int(head.mirror[v]) for v in s}
        pads[name] = s
    # movable borders
    movable = {}
    for k, p in enumerate(rules.PADS):
        name = p["name"] if p["side"] == "M" else p["name"] + ".L"
        kind = p.get("movable")
        s = pads[name]
        if kind == "eye":
            movable[name] = s & set(head.loops["eye.L"])
        elif kind == "mouth":
            movable[name] = s & set(head.loops["mouth"])
        elif kind == "nostril":
            movable[name] = {v for v in s if any(w in pit for w in head.nbr[v])}
        else:
            movable[name] = set()
    # handles
    handles = {}
    for k, p in enumerate(rules.PADS):
        name = p["name"] if p["side"] == "M" else p["name"] + ".L"
        s = pads[name]
        border = head.pad_border(s)
        interior = sorted(v for v in s - border if head.left(v) and head.normal[v, 2] > -0.2)
        hs = []
        for h in p["handles"]:
            if "peak" in h:
                m = head.unit_magnitude(h["peak"])
                v = max(interior, key=lambda v: (m[v], -v))
                if m[v] <= 0:
                    fail(f"{name}: face unit {h['peak']} does not move the pad's interior")
            else:
                hu, hy = h["at"]
                cand = [v for v in interior if (not head.midline(v)) == (hu > 0 or h.get("pair", False))] if p["side"] == "M" else interior
                if not cand:
                    fail(f"{name}.{h['name']}: no interior vertex to snap to")
                v = min(cand, key=lambda v: ((head.u[v] - hu) ** 2 + (head.y[v] - hy) ** 2, v))
            hs.append((h["name"], int(v), h.get("pair", False)))
        handles[name] = hs
    return face, pit, pads, movable, handles, cells


def mirror_name(name):
    parts = name.split(".")
    return ".".join({"L": "R", "R": "L"}.get(t, t) for t in parts)


def to_json(head, pads, movable, handles):
    out_pads = []
    for p in rules.PADS:
        if p["side"] == "M":
            name = p["name"]
            hl = []
            for hname, v, pair in handles[name]:
                if pair:
                    hl.append({"name": f"{name}.L.{hname}", "vertex": v, "twin": f"{name}.R.{hname}"})
                    hl.append({"name": f"{name}.R.{hname}", "vertex": int(head.mirror[v]), "twin": f"{name}.L.{hname}"})
                else:
                    hl.append({"name": f"{name}.{hname}", "vertex": v, "twin": f"{name}.{hname}"})
            out_pads.append(pad_json(name, "M", p["cage"], pads[name], movable[name], hl))
        else:
            for side in "LR":
                nl = p["name"] + ".L"
                name = p["name"] + "." + side
                m = (lambda v: v) if side == "L" else (lambda v: int(head.mirror[v]))
                hl = [
                    {"name": f"{name}.{hname}", "vertex": m(v), "twin": mirror_name(f"{name}.{hname}")}
                    for hname, v, _ in handles[nl]
                ]
                out_pads.append(
                    pad_json(name, side, p["cage"], {m(v) for v in pads[nl]}, {m(v) for v in movable[nl]}, hl)
                )
    return {
        "schema": 1,
        "topology": "hm08",
        "source": "scripts/template/make_template.py from scripts/template/rules.py and anny 0.6.2 (MakeHuman HM08, CC0)",
        "indices": "0-based base.obj vertex indices (all 19158); welded face vertex i = head.json base_vertices[i]",
        "pads": out_pads,
    }


def pad_json(name, side, cage, verts, mov, hl):
    return {
        "name": name,
        "side": side,
        "cage": cage,
        "vertices": sorted(int(v) for v in verts),
        "movableBorder": sorted(int(v) for v in mov),
        "handles": hl,
    }


def dumps(doc):
    """Compact but readable: one line per pad field, one line per handle."""
    lines = ["{"]
    for key in ("schema", "topology", "source", "indices"):
        lines.append(f"  {json.dumps(key)}: {json.dumps(doc[key])},")
    lines.append('  "pads": [')
    for i, p in enumerate(doc["pads"]):
        lines.append("    {")
        lines.append(f'      "name": {json.dumps(p["name"])}, "side": {json.dumps(p["side"])}, "cage": {json.dumps(p["cage"])},')
        lines.append(f'      "vertices": {json.dumps(p["vertices"])},')
        lines.append(f'      "movableBorder": {json.dumps(p["movableBorder"])},')
        lines.append('      "handles": [')
        for j, h in enumerate(p["handles"]):
            lines.append("        " + json.dumps(h) + ("," if j + 1 < len(p["handles"]) else ""))
        lines.append("      ]")
        lines.append("    }" + ("," if i + 1 < len(doc["pads"]) else ""))
    lines.append("  ]")
    lines.append("}")
    return "\n".join(lines) + "\n"


# ---------------------------------------------------------------------------- check


def check(head, doc, face=None):
    """Checks a template document against the head; returns a list of report lines. Fails loudly."""
    if doc.get("schema") != 1 or doc.get("topology") != "hm08":
        fail("schema must be 1 and topology 'hm08'")
    pads = doc["pads"]
    byname = {}
    for p in pads:
        if p["name"] in byname:
            fail(f"duplicate pad name {p['name']}")
        byname[p["name"]] = p
        if p["side"] not in ("L", "R", "M") or p["cage"] not in ("upper", "lower"):
            fail(f"{p['name']}: bad side or cage")
    hnames = {}
    for p in pads:
        s = set(p["vertices"])
        if len(s) != len(p["vertices"]):
            fail(f"{p['name']}: repeated vertices")
        bad = sorted(v for v in s if v not in head.vset)
        if bad:
            fail(f"{p['name']}: vertices not on the head: {bad[:10]}")
        lo, hi = rules.PAD_SIZE
        if not lo <= len(s) <= hi:
            fail(f"{p['name']}: {len(s)} vertices, outside {rules.PAD_SIZE}")
        comps = head.components(s)
        if len(comps) != 1:
            fail(f"{p['name']}: {len(comps)} pieces (sizes {[len(c) for c in comps]}), must be one patch")
        border = head.pad_border(s)
        mov = set(p["movableBorder"])
        if not mov <= border:
            fail(f"{p['name']}: movable border vertices not on its border: {sorted(mov - border)[:10]}")
        if len(p["handles"]) < (2 if "Lip" in p["name"] else 1):
            fail(f"{p['name']}: too few handles")
        for h in p["handles"]:
            if h["name"] in hnames:
                fail(f"handle {h['name']} in two places")
            hnames[h["name"]] = (p["name"], h)
            if h["vertex"] not in s:
                fail(f"handle {h['name']} is not in its pad {p['name']}")
            if h["vertex"] in border:
                fail(f"handle {h['name']} lies on the border of {p['name']}")
            if head.normal[h["vertex"], 2] < -0.2:
                fail(f"handle {h['name']} faces backwards")
    for n, (pn, h) in hnames.items():
        t = h["twin"]
        if t not in hnames:
            fail(f"handle {n}: twin {t} does not exist")
        th = hnames[t][1]
        if th["twin"] != n:
            fail(f"handle {n}: twin {t} is not reciprocal")
        if int(head.mirror[h["vertex"]]) != th["vertex"]:
            fail(f"handle {n}: vertex {h['vertex']} mirrors to {head.mirror[h['vertex']]}, twin {t} is at {th['vertex']}")
    # mirror symmetry of the pads
    for p in pads:
        twin = byname.get(mirror_name(p["name"]))
        if twin is None:
            fail(f"{p['name']}: no mirror pad {mirror_name(p['name'])}")
        mv = sorted(int(head.mirror[v]) for v in p["vertices"])
        if mv != twin["vertices"]:
            fail(f"{p['name']}: vertex set is not the mirror of {twin['name']}")
        if sorted(int(head.mirror[v]) for v in p["movableBorder"]) != twin["movableBorder"]:
            fail(f"{p['name']}: movable border is not the mirror of {twin['name']}")
        if twin["cage"] != p["cage"]:
            fail(f"{p['name']}: cage differs from its mirror")
    # coverage of the front of the face, and nothing behind
    covered = set(v for p in pads for v in p["vertices"])
    if face is None:
        face = face_region(head)
    holes = sorted(face - covered)
    if holes:
        fail(f"{len(holes)} vertices of the front of the face are in no pad, e.g. {holes[:10]}")
    stray = sorted(v for v in covered - face)
    report = []
    if stray:
        fail(f"{len(stray)} pad vertices outside the face region (back of the head, ears, neck are static), e.g. {stray[:10]}")
    # overlaps between neighbouring pads
    owner = {}
    for p in pads:
        for v in p["vertices"]:
            owner.setdefault(v, []).append(p["name"])
    # no static seams: a fixed border vertex of a pad inside the face must lie inside another pad
    # (in it and off its fixed border), so that where pads meet, the skin still moves
    sets = {p["name"]: set(p["vertices"]) for p in pads}
    fixed = {p["name"]: head.pad_border(sets[p["name"]]) - set(p["movableBorder"]) for p in pads}
    edge = {v for v in face if v in head.boundary or any(w not in face for w in head.nbr[v])}
    seams = {}
    for p in pads:
        for v in fixed[p["name"]]:
            if v in edge:
                continue
            if not any(v in sets[q] and v not in fixed[q] for q in owner[v] if q != p["name"]):
                seams.setdefault(p["name"], []).append(v)
    if seams:
        fail("fixed pad borders inside the face that no other pad moves (a static seam): "
             + "; ".join(f"{k}: {len(v)} e.g. {sorted(v)[:6]}" for k, v in sorted(seams.items())))
    neighbours = set()
    for x in covered:
        for y_ in head.nbr[x]:
            for pa in owner[x]:
                for pb in owner.get(y_, []):
                    if pa < pb:
                        neighbours.add((pa, pb))
    overlapping = sorted((a, b) for a, b in neighbours if sets[a] & sets[b])
    multi = sum(1 for v in covered if len(owner[v]) > 1)
    # cage rule and movable borders present where the paper wants them
    for p in pads:
        base = p["name"].split(".")[0]
        if base in ("lowerLip", "chin", "jowl") and p["cage"] != "lower":
            fail(f"{p['name']} must be in the lower cage")
        if base in ("upperLip", "lowerLip", "upperEyelid", "lowerEyelid", "nostril") and not p["movableBorder"]:
            fail(f"{p['name']} needs a movable border")
    nh = sum(len(p["handles"]) for p in pads)
    report.append(
        f"ok: {len(pads)} pads, {nh} handles, {len(covered)} pad vertices ({multi} in two or more pads), "
        f"face region {len(face)} vertices all covered, {len(overlapping)} overlapping neighbour pairs, mirror-symmetric"
    )
    return report


_FACE_CACHE = {}


def face_region(head):
    key = id(head)
    if key not in _FACE_CACHE:
        neck = head.dijkstra(set(head.loops["neck"]))
        _FACE_CACHE[key] = {
            v
            for v in head.vertices
            if inside(rules.FACE, abs(head.u[v]), head.y[v]) and neck.get(v, (math.inf,))[0] >= rules.NECK_CLEARANCE_CM
        }
    return _FACE_CACHE[key]


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--anny-dir", default=os.environ.get("FATPAD_ANNY_DIR", os.path.join(ROOT, "target", "anny-0.6.2")))
    ap.add_argument("--head", default=os.path.join(ROOT, "public", "templates", "hm08", "head.json"))
    ap.add_argument("-o", "--output", default=os.path.join(ROOT, "public", "templates", "hm08", "fatpads.json"))
    ap.add_argument("--check", metavar="FATPADS.json", help="only check an existing template")
    ap.add_argument("--force", action="store_true", help="write the output even when a check fails (to look at it)")
    a = ap.parse_args()
    try:
        head = Head(a.anny_dir, a.head)
        if a.check:
            for line in check(head, json.load(open(a.check))):
                print(line)
            return 0
        face, pit, pads, movable, handles, _ = generate(head)
        doc = to_json(head, pads, movable, handles)
        text = dumps(doc)
        if a.force:
            with open(a.output, "w") as f:
                f.write(text)
        for line in check(head, json.loads(text), face):
            print(line)
        with open(a.output, "w") as f:
            f.write(text)
        for p in doc["pads"]:
            print(f"  {p['name']:26s} {p['cage']:5s} {len(p['vertices']):4d} vertices, {len(p['movableBorder']):2d} movable, {len(p['handles'])} handles")
        print(a.output)
    except TemplateError as e:
        print(f"make_template: {e}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
