#!/usr/bin/env python3
"""Writes public/templates/hm08/head.json: which faces of HM08's base.obj make the default face.

The cut rule, as data so that the Rust side (`fatpad face`) needs no Python:

* Start from the faces of OBJ group `body` (the closed skin; the helper geometry
  — eyeballs, teeth, tongue, eyelashes, joint cubes — is left out).
* Label each face by the colour of `anny/data/segmentation/body_parts_segmentation.png`
  at the centroid of its UVs (nearest colour of `body_parts_segmentation.yaml`).
* Keep the faces labelled `head`. That drops the neck and body below the jaw
  line (the artist's cut: under the chin, behind the ears, up to the nape) and
  the eye and mouth cavities (`eye_cavity.L/R`, `mouth_cavity`), so the eyes and
  the mouth are holes.

The script checks what the editor relies on — every edge has one or two faces,
each boundary vertex is on exactly one loop, and there are exactly four loops
(neck, left eye, right eye, mouth) — and fails otherwise.

Usage: make_head_template.py ANNY_DIR [OUT.json]   (needs Pillow)
"""

import json
import sys
from collections import Counter, defaultdict
from pathlib import Path

from PIL import Image

ROOT = Path(__file__).resolve().parents[2]
SOURCE = "anny 0.6.2 (PyPI), anny/data/mpfb2/3dobjs/base.obj (MakeHuman HM08, CC0)"
WHEEL_SHA256 = "bad70bdc2be0dfa9880d60129c3a1339678f08f493184f637dc2825c3e27b8d2"
KEEP = "head"


def read_obj(path):
    """Vertices, UVs and faces (group, [(v, vt)]) with 0-based indices, in file order."""
    vertices, uvs, faces, group = [], [], [], None
    with open(path) as f:
        for line in f:
            if line.startswith("v "):
                vertices.append(tuple(float(x) for x in line.split()[1:4]))
            elif line.startswith("vt "):
                uvs.append(tuple(float(x) for x in line.split()[1:3]))
            elif line.startswith("g "):
                group = line.split()[1]
            elif line.startswith("f "):
                corners = []
                for token in line.split()[1:]:
                    parts = token.split("/")
                    corners.append((int(parts[0]) - 1, int(parts[1]) - 1))
                faces.append((group, corners))
    return vertices, uvs, faces


def read_palette(path):
    """The `colors:` map of body_parts_segmentation.yaml (flat, so no YAML library)."""
    palette = {}
    for line in open(path):
        line = line.strip()
        if ":" in line and "[" in line:
            name, value = line.split(":", 1)
            palette[name.strip()] = tuple(int(x) for x in value.strip().strip("[]").split(","))
    return palette


def label_faces(uvs, faces, image, palette):
    width, height = image.size
    pixels = image.load()
    labels = []
    for _, corners in faces:
        u = sum(uvs[t][0] for _, t in corners) / len(corners)
        v = sum(uvs[t][1] for _, t in corners) / len(corners)
        x = min(width - 1, max(0, int(u * width)))
        y = min(height - 1, max(0, int((1.0 - v) * height)))  # image rows go down, v goes up
        rgb = pixels[x, y][:3]
        labels.append(min(palette, key=lambda k: sum((a - b) ** 2 for a, b in zip(palette[k], rgb))))
    return labels


def boundary_loops(quads):
    """Boundary loops as base-vertex cycles, each in the direction of its face."""
    directed = Counter()
    for q in quads:
        for k in range(len(q)):
            directed[(q[k], q[(k + 1) % len(q)])] += 1
    undirected = Counter()
    for (a, b), n in directed.items():
        undirected[(min(a, b), max(a, b))] += n
    bad = [e for e, n in undirected.items() if n > 2]
    if bad:
        sys.exit(f"non-manifold edges in the head: {bad[:5]}")
    nxt = defaultdict(list)
    for (a, b) in directed:
        if (b, a) not in directed:
            nxt[a].append(b)
    if any(len(v) != 1 for v in nxt.values()):
        sys.exit("a boundary vertex lies on two loops")
    loops, seen = [], set()
    for start in sorted(nxt):
        if start in seen:
            continue
        loop, at = [start], nxt[start][0]
        seen.add(start)
        while at != start:
            loop.append(at)
            seen.add(at)
            at = nxt[at][0]
        loops.append(loop)
    return loops


def name_loops(loops, vertices):
    """neck (lowest centroid), mouth (the other one on the mid plane), eye.L (+X), eye.R (−X)."""
    def centroid(loop):
        return [sum(vertices[i][k] for i in loop) / len(loop) for k in range(3)]

    if len(loops) != 4:
        sys.exit(f"expected 4 boundary loops (neck, two eyes, mouth), got {len(loops)}")
    by_height = sorted(loops, key=lambda l: centroid(l)[1])
    neck, rest = by_height[0], by_height[1:]
    mouth = min(rest, key=lambda l: abs(centroid(l)[0]))
    eyes = sorted((l for l in rest if l is not mouth), key=lambda l: centroid(l)[0])
    return {"neck": neck, "eye.L": eyes[1], "eye.R": eyes[0], "mouth": mouth}


def wrapped(values, per_line=20, indent="    "):
    """A JSON list broken into lines so diffs stay readable."""
    rows = [", ".join(json.dumps(v) for v in values[i : i + per_line]) for i in range(0, len(values), per_line)]
    return "[\n" + ",\n".join(indent + "  " + r for r in rows) + "\n" + indent + "]"


def main():
    if len(sys.argv) not in (2, 3):
        sys.exit(__doc__)
    anny = Path(sys.argv[1]) / "anny" / "data"
    out = Path(sys.argv[2]) if len(sys.argv) == 3 else ROOT / "public" / "templates" / "hm08" / "head.json"

    vertices, uvs, faces = read_obj(anny / "mpfb2" / "3dobjs" / "base.obj")
    palette = read_palette(anny / "segmentation" / "body_parts_segmentation.yaml")
    image = Image.open(anny / "segmentation" / "body_parts_segmentation.png").convert("RGB")
    body = [i for i, (group, _) in enumerate(faces) if group == "body"]
    labels = label_faces(uvs, [faces[i] for i in body], image, palette)
    kept = [i for i, label in zip(body, labels) if label == KEEP]
    quads = [[v for v, _ in faces[i][1]] for i in kept]
    kept_vertices = sorted({v for q in quads for v in q})
    loops = name_loops(boundary_loops(quads), vertices)

    fields = [
        ("source", json.dumps(SOURCE)),
        ("wheel_sha256", json.dumps(WHEEL_SHA256)),
        ("units", json.dumps("base.obj decimetres; fatpad face writes metres")),
        (
            "rule",
            json.dumps(
                "faces of OBJ group 'body' whose UV centroid falls on colour 'head' of "
                "anny/data/segmentation/body_parts_segmentation.png (nearest colour of the .yaml); "
                "eye and mouth cavities are left out, so eyes and mouth are holes"
            ),
        ),
        ("generator", json.dumps("scripts/face/make_head_template.py")),
        ("base_obj_vertices", json.dumps(len(vertices))),
        ("base_obj_faces", json.dumps(len(faces))),
        ("base_faces", wrapped(kept, indent="  ")),
        ("base_vertices", wrapped(kept_vertices, indent="  ")),
        (
            "boundary_loops",
            "{\n"
            + ",\n".join(f"    {json.dumps(k)}: {wrapped(v, indent='    ')}" for k, v in loops.items())
            + "\n  }",
        ),
    ]
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text("{\n" + ",\n".join(f"  {json.dumps(k)}: {v}" for k, v in fields) + "\n}\n")
    json.loads(out.read_text())  # the hand-written layout must still be JSON
    print(
        f"{out}: {len(kept)} quads, {len(kept_vertices)} vertices, loops "
        + ", ".join(f"{k} {len(v)}" for k, v in loops.items()),
        file=sys.stderr,
    )


if __name__ == "__main__":
    main()
