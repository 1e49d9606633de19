#!/usr/bin/env python3
"""Renders the fat pads of rig files (`fatpad rig` output) side by side to one PNG.

Python's standard library only (no numpy, no matplotlib): reads each rig .glb (its
face mesh, the pads and handles in `mesh.extras.fatpad`, the frame in
`mesh.extras.fatpadTransfer`), turns the head into the template's frame (+Y up, +Z
front) with that frame, and draws a front and a three-quarter view with a flat-shaded
z-buffer rasteriser: each triangle whose three corners are in one pad takes that pad's
colour (triangles in no pad grey), handles are black dots.

Usage: render_rig_pads.py OUT.png RIG.glb[=LABEL] [RIG.glb[=LABEL] ...]
"""

import json
import math
import struct
import sys
import zlib

PALETTE = {  # the same colours as scripts/template/render_pads.py
    "foreheadCentral": (0x8F, 0xD1, 0x4F), "foreheadMiddle": (0xC1, 0x7F, 0xE0),
    "lateralTemporalCheek": (0x5B, 0x6E, 0xE1), "brow": (0xE0, 0x45, 0x3A),
    "upperEyelid": (0x3C, 0xBF, 0x5A), "lowerEyelid": (0xF2, 0xC1, 0x2E),
    "lateralOrbital": (0xF0, 0x8A, 0x24), "nasalDorsum": (0xA8, 0x45, 0xC9),
    "noseTip": (0xFF, 0x7F, 0x50), "nostril": (0x1F, 0x77, 0xB4), "medialCheek": (0x4F, 0xC3, 0xD9),
    "middleCheek": (0xE8, 0xE0, 0x4A), "nasolabial": (0xD9, 0x4F, 0x8A), "upperLip": (0xC2, 0x18, 0x5B),
    "lowerLip": (0xFF, 0x9D, 0xB8), "chin": (0x3F, 0x51, 0xB5), "jowl": (0x26, 0xA6, 0x9A),
}
GREY = (0xB8, 0xB0, 0xA8)
SIZE = 360  # pixels per view


def read_glb(path):
    data = open(path, "rb").read()
    if data[:4] != b"glTF":
        sys.exit(f"{path}: not a .glb")
    json_len = struct.unpack_from("<I", data, 12)[0]
    doc = json.loads(data[20:20 + json_len])
    bin_start = 20 + json_len + 8
    return doc, data[bin_start:]


def accessor(doc, binary, index):
    """The values of an accessor (no sparse), as a flat list."""
    a = doc["accessors"][index]
    view = doc["bufferViews"][a["bufferView"]]
    fmt = {5121: "B", 5123: "H", 5125: "I", 5126: "f"}[a["componentType"]]
    comps = {"SCALAR": 1, "VEC2": 2, "VEC3": 3}[a["type"]]
    start = view.get("byteOffset", 0) + a.get("byteOffset", 0)
    return list(struct.unpack_from(f"<{a['count'] * comps}{fmt}", binary, start))


def load_rig(path):
    doc, binary = read_glb(path)
    mesh = next(m for m in doc["meshes"] if "fatpad" in (m.get("extras") or {}))
    prim = mesh["primitives"][0]
    pos = accessor(doc, binary, prim["attributes"]["POSITION"])
    welded = [int(w) for w in accessor(doc, binary, prim["attributes"]["_FATPAD_WELDED"])]
    n = mesh["extras"]["fatpad"]["weldedVertexCount"]
    rest = [None] * n
    for r, w in enumerate(welded):
        if rest[w] is None:
            rest[w] = (pos[3 * r], pos[3 * r + 1], pos[3 * r + 2])
    idx = accessor(doc, binary, prim["indices"])
    tris = []
    for k in range(0, len(idx), 3):
        t = (welded[idx[k]], welded[idx[k + 1]], welded[idx[k + 2]])
        if len(set(t)) == 3:
            tris.append(t)
    fatpad = mesh["extras"]["fatpad"]
    pad_of = [None] * n
    for pad in fatpad["pads"]:
        base = pad["name"].split(".")[0]
        if isinstance(pad["vertices"], int):
            for v in accessor(doc, binary, pad["vertices"]):
                pad_of[int(v)] = base
    handles = [h["vertex"] for h in fatpad["handles"]]
    frame = (mesh["extras"].get("fatpadTransfer") or {}).get("frame", {}).get("to_template")
    if frame:
        s, r, t = frame["scale"], frame["rotation"], frame["translation"]
        # `rotation` is the 3×3 matrix's columns, as glam writes a DMat3.
        def to_template(p):
            return tuple(s * (r[c] * p[0] + r[3 + c] * p[1] + r[6 + c] * p[2]) + t[c] for c in range(3))
        rest = [to_template(p) for p in rest]
    return rest, tris, pad_of, handles


def rotate_y(p, angle):
    c, s = math.cos(angle), math.sin(angle)
    return (c * p[0] + s * p[2], p[1], -s * p[0] + c * p[2])


def render(rest, tris, pad_of, handles, angle, image, ox, width):
    pts = [rotate_y(p, angle) for p in rest]
    face_pts = [pts[v] for t in tris for v in t if pad_of[v]] or pts
    xs = [p[0] for p in face_pts]
    ys = [p[1] for p in face_pts]
    cx, cy = (min(xs) + max(xs)) / 2, (min(ys) + max(ys)) / 2
    span = max(max(xs) - min(xs), max(ys) - min(ys)) * 1.35
    scale = SIZE / span

    def px(p):
        return ((p[0] - cx) * scale + SIZE / 2, (cy - p[1]) * scale + SIZE / 2, p[2])

    screen = [px(p) for p in pts]
    depth = [[-1e30] * SIZE for _ in range(SIZE)]
    light = (0.3, 0.4, 0.866)
    for t in tris:
        a, b, c = (pts[v] for v in t)
        u = (b[0] - a[0], b[1] - a[1], b[2] - a[2])
        w = (c[0] - a[0], c[1] - a[1], c[2] - a[2])
        nrm = (u[1] * w[2] - u[2] * w[1], u[2] * w[0] - u[0] * w[2], u[0] * w[1] - u[1] * w[0])
        ln = math.sqrt(sum(x * x for x in nrm)) or 1.0
        shade = abs(sum(nrm[k] * light[k] for k in range(3)) / ln)
        pads = {pad_of[v] for v in t}
        base = PALETTE.get(pads.pop(), GREY) if len(pads) == 1 and None not in pads else GREY
        colour = tuple(int(x * (0.35 + 0.65 * shade)) for x in base)
        (x0, y0, z0), (x1, y1, z1), (x2, y2, z2) = (screen[v] for v in t)
        area = (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0)
        if area == 0:
            continue
        for y in range(max(0, int(min(y0, y1, y2))), min(SIZE, int(max(y0, y1, y2)) + 1)):
            for x in range(max(0, int(min(x0, x1, x2))), min(SIZE, int(max(x0, x1, x2)) + 1)):
                fx, fy = x + 0.5, y + 0.5
                l1 = ((x2 - fx) * (y0 - fy) - (x0 - fx) * (y2 - fy)) / area
                l2 = ((x0 - fx) * (y1 - fy) - (x1 - fx) * (y0 - fy)) / area
                l0 = 1 - l1 - l2
                if l0 < 0 or l1 < 0 or l2 < 0:
                    continue
                z = l0 * z0 + l1 * z1 + l2 * z2
                if z > depth[y][x]:
                    depth[y][x] = z
                    image[y][ox + x] = colour
    for v in handles:
        x, y, z = screen[v]
        if not (0 <= int(x) < SIZE and 0 <= int(y) < SIZE) or z < depth[int(y)][int(x)] - 0.004:
            continue
        for dy in range(-2, 3):
            for dx in range(-2, 3):
                if dx * dx + dy * dy <= 5 and 0 <= int(y) + dy < SIZE and 0 <= int(x) + dx < SIZE:
                    image[int(y) + dy][ox + int(x) + dx] = (0, 0, 0)


def write_png(path, image):
    height, width = len(image), len(image[0])
    raw = b"".join(b"\x00" + bytes(c for px in row for c in px) for row in image)
    chunk = lambda tag, data: struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data))
    png = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0))
    png += chunk(b"IDAT", zlib.compress(raw, 9)) + chunk(b"IEND", b"")
    open(path, "wb").write(png)


def main():
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    out, rigs = sys.argv[1], sys.argv[2:]
    width = SIZE * 2 * len(rigs)
    image = [[(255, 255, 255)] * width for _ in range(SIZE)]
    for k, arg in enumerate(rigs):
        path = arg.split("=")[0]
        rest, tris, pad_of, handles = load_rig(path)
        render(rest, tris, pad_of, handles, 0.0, image, 2 * k * SIZE, width)
        render(rest, tris, pad_of, handles, math.radians(-35), image, (2 * k + 1) * SIZE, width)
    write_png(out, image)


if __name__ == "__main__":
    main()
