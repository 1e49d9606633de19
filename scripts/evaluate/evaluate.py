#!/usr/bin/env python3
"""Fits reference expressions with Fat Pad cages and with one plain GC cage and
writes the table (and pictures) of docs/evaluation.md. Run by scripts/evaluate/run.sh.

Every figure comes from `fatpad expression` (the target: the rig face plus a
weighted mix of the 52 ARKit units stored in it) and `fatpad fit --json` (the
best pose of each mode, its symmetric RMS and max Hausdorff distance to the
target, point to surface, and the time taken).
"""

import argparse
import json
import os
import subprocess
import sys

# The paper's two action units, and its two study expressions as FACS
# combinations mapped to ARKit units (weights stated in docs/evaluation.md).
HEADLINE = [
    ("AU-2 outer brow raiser", "au2", {"browOuterUpLeft": 1.0, "browOuterUpRight": 1.0}),
    ("AU-12 lip corner puller", "au12", {"mouthSmileLeft": 1.0, "mouthSmileRight": 1.0}),
    (
        "sadness (AU 1+4+15)",
        "sadness",
        {"browInnerUp": 1.0, "browDownLeft": 0.5, "browDownRight": 0.5, "mouthFrownLeft": 1.0, "mouthFrownRight": 1.0},
    ),
    (
        "disgust (AU 9+15+16)",
        "disgust",
        {
            "noseSneerLeft": 1.0,
            "noseSneerRight": 1.0,
            "mouthFrownLeft": 0.6,
            "mouthFrownRight": 0.6,
            "mouthLowerDownLeft": 0.6,
            "mouthLowerDownRight": 0.6,
        },
    ),
]

# Below this unposed RMS (metres) a unit hardly moves the skin (it moves the
# eyeballs or the tongue, which the face does not include).
NO_MOTION = 2e-5


def run(cmd):
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        sys.exit(f"{' '.join(cmd)}: {r.stderr.strip()}")
    return r.stdout


def unit_names(fatpad, rig):
    # The error message of an unknown unit lists a few; the rig's targetNames list all.
    data = open(rig, "rb").read()
    import struct

    json_len = struct.unpack_from("<I", data, 12)[0]
    doc = json.loads(data[20 : 20 + json_len])
    return doc["meshes"][0]["extras"]["targetNames"]


def evaluate(args, key, units):
    target = os.path.join(args.work, f"{key}.obj")
    mix = [a for name, w in units.items() for a in ("--unit", f"{name}={w}")]
    run([args.fatpad, "expression", args.rig, *mix, "-o", target])
    out = {}
    for mode in ("fatpad", "gc"):
        fitted = os.path.join(args.work, f"{key}.{mode}.obj")
        out[mode] = json.loads(run([args.fatpad, "fit", args.rig, "--target", target, "--mode", mode, "--json", "-o", fitted]))
    # The same face baked with the smooth fall-off (same pads, handles and cages): Fat Pad only.
    fitted = os.path.join(args.work, f"{key}.smooth.obj")
    out["smooth"] = json.loads(
        run([args.fatpad, "fit", args.rig_smooth, "--target", target, "--mode", "fatpad", "--json", "-o", fitted])
    )
    return out


def read_obj(path):
    import numpy as np

    v, f = [], []
    for line in open(path):
        w = line.split()
        if not w:
            continue
        if w[0] == "v":
            v.append([float(x) for x in w[1:4]])
        elif w[0] == "f":
            f.append([int(x.split("/")[0]) - 1 for x in w[1:4]])
    return np.array(v), np.array(f)


def picture(args, key, title, result):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np
    from matplotlib.collections import PolyCollection

    ref, tris = read_obj(os.path.join(args.work, f"{key}.obj"))
    fits = {m: read_obj(os.path.join(args.work, f"{key}.{m}.obj"))[0] for m in ("fatpad", "gc")}
    # Front view of the face only (skip the back of the head).
    centre = tris.mean(1)
    keep = np.array([ref[t][:, 2].mean() > 0.06 for t in tris])
    tris = tris[keep]
    light = np.array([0.3, 0.5, 1.0]) / np.linalg.norm([0.3, 0.5, 1.0])
    dist = {m: np.linalg.norm(fits[m] - ref, axis=1) * 1000 for m in fits}
    top = max(1e-3, max(d.max() for d in dist.values()))
    panels = [
        ("reference", ref, None),
        ("Fat Pad fit", fits["fatpad"], None),
        ("GC fit", fits["gc"], None),
        ("Fat Pad − ref (mm)", fits["fatpad"], dist["fatpad"]),
        ("GC − ref (mm)", fits["gc"], dist["gc"]),
    ]
    fig, axes = plt.subplots(1, 5, figsize=(12.5, 3.6))
    cmap = plt.get_cmap("turbo")
    for ax, (name, pos, heat) in zip(axes, panels):
        tri = pos[tris]
        n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        n /= np.linalg.norm(n, axis=1, keepdims=True) + 1e-30
        shade = np.clip(np.abs(n @ light), 0, 1) * 0.8 + 0.15
        if heat is None:
            colors = np.clip(np.stack([shade, shade * 0.8, shade * 0.7], 1), 0, 1)
        else:
            c = cmap(np.clip(heat[tris].mean(1) / top, 0, 1))[:, :3]
            colors = np.clip(c * (0.55 + 0.45 * shade[:, None]), 0, 1)
        order = np.argsort(tri[:, :, 2].mean(1))
        ax.add_collection(PolyCollection(tri[order][:, :, :2], facecolors=colors[order], edgecolors="none"))
        ax.set_aspect("equal")
        ax.autoscale()
        ax.set_axis_off()
        ax.set_title(name, fontsize=9)
    sm = plt.cm.ScalarMappable(cmap=cmap, norm=plt.Normalize(0, top))
    fig.colorbar(sm, ax=axes[3:], fraction=0.04, pad=0.02, label="vertex distance (mm)")
    fp, gc = result["fatpad"], result["gc"]
    fig.suptitle(
        f"{title}: RMS Hausdorff Fat Pad {fp['rms_hausdorff'] * 1000:.2f} mm, GC {gc['rms_hausdorff'] * 1000:.2f} mm,"
        f" unposed {fp['rest_rms_hausdorff'] * 1000:.2f} mm",
        fontsize=10,
    )
    del centre
    path = os.path.join(args.pictures, f"{key}.png")
    fig.savefig(path, dpi=64)
    plt.close(fig)
    return path


def row(name, r, note=""):
    fp, gc, sm = r["fatpad"], r["gc"], r["smooth"]
    mm = lambda x: f"{x * 1000:.3f}"
    rest = fp["rest_rms_hausdorff"]
    ratio = fp["rms_hausdorff"] / gc["rms_hausdorff"] if gc["rms_hausdorff"] > 0 else float("nan")
    if rest < NO_MOTION:
        note = note or "no skin motion"
    return (
        f"| {name} | {mm(rest)} | {mm(fp['rms_hausdorff'])} | {mm(gc['rms_hausdorff'])} | {ratio:.2f} |"
        f" {mm(sm['rms_hausdorff'])} |"
        f" {mm(fp['max_hausdorff'])} | {mm(gc['max_hausdorff'])} | {mm(fp['unreachable_vertex_rms'])} |"
        f" {fp['seconds']:.3f} | {gc['seconds']:.2f} | {note} |"
    )


HEADER = (
    "| expression | unposed | Fat Pad | GC | Fat Pad / GC | Fat Pad, smooth fall-off | Fat Pad max | GC max |"
    " Fat Pad out of reach (vertex RMS) | Fat Pad s | GC s | note |\n|---|---|---|---|---|---|---|---|---|---|---|---|"
)


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--fatpad", required=True)
    p.add_argument("--rig", required=True)
    p.add_argument("--rig-smooth", required=True, help="the same face baked with --falloff smooth")
    p.add_argument("--work", required=True)
    p.add_argument("--template", required=True)
    p.add_argument("--out", required=True)
    p.add_argument("--pictures", required=True)
    p.add_argument("--no-pictures-if-zero", default="1")
    args = p.parse_args()
    os.makedirs(args.pictures, exist_ok=True)
    os.makedirs(args.work, exist_ok=True)
    results = {}
    lines = [HEADER]
    for title, key, units in HEADLINE:
        r = evaluate(args, key, units)
        results[key] = r
        lines.append(row(title, r))
        if args.no_pictures_if_zero != "0":
            picture(args, key, title, r)
        print(key, r["fatpad"]["rms_hausdorff"], r["gc"]["rms_hausdorff"], file=sys.stderr)
    headline = "\n".join(lines)
    lines = [HEADER]
    stats = {"units": 0, "moving": 0, "half": 0, "better": 0, "below_1mm": 0, "smooth_better": 0, "smooth_half": 0}
    for name in unit_names(args.fatpad, args.rig):
        r = evaluate(args, name, {name: 1.0})
        results[name] = r
        lines.append(row(f"`{name}`", r))
        fp, gc = r["fatpad"]["rms_hausdorff"], r["gc"]["rms_hausdorff"]
        stats["units"] += 1
        if r["fatpad"]["rest_rms_hausdorff"] >= NO_MOTION:
            stats["moving"] += 1
            stats["half"] += fp <= 0.5 * gc
            stats["better"] += fp < gc
            stats["below_1mm"] += fp < 1e-3
            sm = r["smooth"]["rms_hausdorff"]
            stats["smooth_better"] += sm < gc
            stats["smooth_half"] += sm <= 0.5 * gc
        print(name, fp, gc, file=sys.stderr)
    units = "\n".join(lines)
    fp_t = [r["fatpad"]["seconds"] for r in results.values()]
    gc_t = [r["gc"]["seconds"] for r in results.values()]
    summary = (
        f"Of the {stats['units']} units, {stats['moving']} move the skin (unposed RMS ≥ {NO_MOTION * 1000:.2f} mm). "
        f"On those, Fat Pad's best fit is at most half of GC's on **{stats['half']}**, better than GC's on "
        f"**{stats['better']}**, and below 1 mm on **{stats['below_1mm']}**; with the smooth fall-off, better "
        f"than GC's on **{stats['smooth_better']}** and at most half on **{stats['smooth_half']}**. "
        f"Fit time: Fat Pad median {sorted(fp_t)[len(fp_t) // 2]:.3f} s (max {max(fp_t):.3f} s), "
        f"GC median {sorted(gc_t)[len(gc_t) // 2]:.2f} s (max {max(gc_t):.2f} s)."
    )
    text = open(args.template).read()
    text = text.replace("{HEADLINE}", headline).replace("{UNITS}", units).replace("{SUMMARY}", summary)
    open(args.out, "w").write(text)
    json.dump(results, open(os.path.join(args.work, "results.json"), "w"), indent=1)
    print(args.out)


if __name__ == "__main__":
    main()
