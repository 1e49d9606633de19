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
import statistics
import subprocess
import sys

# The paper's two action units and its two study expressions as FACS combinations
# of ARKit units: the one list is fatpad_core::combinations, read through `fatpad
# combinations --json` (weights stated in docs/evaluation.md). [(label, id, {unit: weight})].
HEADLINE = []


def read_headline(fatpad):
    out = json.loads(run([fatpad, "combinations", "--json"]))
    return [(c["label"], c["id"], {name: w for name, w in c["mix"]}) for c in out]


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


def make_target(args, key, units):
    target = os.path.join(args.work, f"{key}.obj")
    mix = [a for name, w in units.items() for a in ("--unit", f"{name}={w}")]
    run([args.fatpad, "expression", args.rig, *mix, "-o", target])
    return target


def evaluate(args, key, units):
    target = make_target(args, key, units)
    out = {}
    for mode in ("fatpad", "gc"):
        fitted = os.path.join(args.work, f"{key}.{mode}.obj")
        out[mode] = json.loads(run([args.fatpad, "fit", args.rig, "--target", target, "--mode", mode, "--json", "-o", fitted]))
    # The paper's rig of the same face (same pads, handles and cages; eq. 1, full Green
    # displacement, no jaw): Fat Pad only.
    fitted = os.path.join(args.work, f"{key}.paper.obj")
    out["paper"] = json.loads(
        run([args.fatpad, "fit", args.rig_paper, "--target", target, "--mode", "fatpad", "--json", "-o", fitted])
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

    ref, tris = read_obj(os.path.join(args.work, f"{key}.obj"))
    fits = {m: read_obj(os.path.join(args.work, f"{key}.{m}.obj"))[0] for m in ("fatpad", "gc")}
    # Front view of the face only (skip the back of the head).
    centre = tris.mean(1)
    keep = np.array([ref[t][:, 2].mean() > 0.06 for t in tris])
    tris = tris[keep]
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
        shade_face(ax, pos, tris, heat, top)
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
    fp, gc, paper = r["fatpad"], r["gc"], r["paper"]
    mm = lambda x: f"{x * 1000:.3f}"
    rest = fp["rest_rms_hausdorff"]
    ratio = fp["rms_hausdorff"] / gc["rms_hausdorff"] if gc["rms_hausdorff"] > 0 else float("nan")
    if rest < NO_MOTION:
        note = note or "no skin motion"
    return (
        f"| {name} | {mm(rest)} | {mm(fp['rms_hausdorff'])} | {mm(gc['rms_hausdorff'])} | {ratio:.2f} |"
        f" {mm(paper['rms_hausdorff'])} |"
        f" {mm(fp['max_hausdorff'])} | {mm(gc['max_hausdorff'])} | {mm(fp['unreachable_vertex_rms'])} |"
        f" {fp['seconds']:.3f} | {gc['seconds']:.2f} | {note} |"
    )


HEADER = (
    "| expression | unposed | Fat Pad | GC | Fat Pad / GC | Fat Pad, paper's rig | Fat Pad max | GC max |"
    " Fat Pad out of reach (vertex RMS) | Fat Pad s | GC s | note |\n|---|---|---|---|---|---|---|---|---|---|---|---|"
)


# ----------------------------------------------------------------------------- study
# The scripted person of `fatpad study` (crates/fatpad-core/src/study.rs): after how many
# drags the RMS is reported, and how many drags the study runs.
STUDY_DRAGS = 20
STUDY_AT = (5, 10, 20)


def study(args, key, units):
    """`fatpad study --json` in both modes on the expression's target."""
    target = make_target(args, key, units)
    drags = ["--drags", str(STUDY_DRAGS), "--json"]
    # --study-args: a candidate rig setting for the Fat Pad studies (docs/rig-candidates.md).
    fp = args.study_args.split()
    out = {
        mode: json.loads(run([args.fatpad, "study", args.rig, "--target", target, "--mode", mode, *drags,
                              *(fp if mode == "fatpad" else [])]))
        for mode in ("fatpad", "gc")
    }
    # The paper's rig of the same face (same pads, handles and cages).
    out["paper"] = json.loads(run([args.fatpad, "study", args.rig_paper, "--target", target, "--mode", "fatpad",
                                   *drags, *fp]))
    return out


def rms_after(s, k):
    """RMS after k drags (0: unposed); past an early stop, the final figure."""
    curve = s["curve"]
    if k == 0 or not curve:
        return s["rest_rms_hausdorff"]
    return curve[min(k, len(curve)) - 1]["rms_hausdorff"]


def study_row(name, r):
    fp, gc = r["fatpad"], r["gc"]
    rest = fp["rest_rms_hausdorff"]
    mm = lambda x: f"{x * 1000:.3f}"
    cells = [mm(rest)]
    cells += [mm(rms_after(fp, k)) for k in STUDY_AT]
    cells += [mm(rms_after(gc, k)) for k in STUDY_AT]
    f10, g10 = rms_after(fp, 10), rms_after(gc, 10)
    ratio = f"{f10 / g10:.2f}" if g10 > 0 else "nan"
    removed = f"{100 * (1 - f10 / rest):.0f} %" if rest > 0 else "–"
    cells += [ratio, removed, mm(rms_after(r["paper"], 10)), f"{fp['undos']}", f"{gc['undos']}"]
    return f"| {name} | " + " | ".join(cells) + " |"


STUDY_HEADER = (
    "| expression | unposed | Fat Pad 5 | Fat Pad 10 | Fat Pad 20 | GC 5 | GC 10 | GC 20 |"
    " Fat Pad / GC at 10 | Fat Pad removed at 10 | paper's rig 10 | Fat Pad undos | GC undos |\n"
    "|---|---|---|---|---|---|---|---|---|---|---|---|---|"
)


def median(xs):
    xs = sorted(xs)
    n = len(xs)
    return xs[n // 2] if n % 2 else 0.5 * (xs[n // 2 - 1] + xs[n // 2])


def study_summary(headline, units):
    """The figures of issue 11, from the study results (units: those that move the skin)."""
    removed = lambda s, k: 1 - rms_after(s, k) / s["rest_rms_hausdorff"]
    moving = {k: r for k, r in units.items() if r["fatpad"]["rest_rms_hausdorff"] >= NO_MOTION}
    out = {
        "units": len(moving),
        "median_removed_10": median([removed(r["fatpad"], 10) for r in moving.values()]),
        "median_removed_20": median([removed(r["fatpad"], 20) for r in moving.values()]),
        "gc_median_removed_10": median([removed(r["gc"], 10) for r in moving.values()]),
        "paper_median_removed_10": median([removed(r["paper"], 10) for r in moving.values()]),
        "paper_median_removed_20": median([removed(r["paper"], 20) for r in moving.values()]),
        "paper_median_ratio_10": median([rms_after(r["paper"], 10) / rms_after(r["gc"], 10) for r in moving.values()]),
        "paper_better_10": sum(rms_after(r["paper"], 10) < rms_after(r["gc"], 10) for r in moving.values()),
        "median_ratio_10": median([rms_after(r["fatpad"], 10) / rms_after(r["gc"], 10) for r in moving.values()]),
        "better_10": sum(rms_after(r["fatpad"], 10) < rms_after(r["gc"], 10) for r in moving.values()),
        "jaw_open_10": rms_after(units["jawOpen"]["fatpad"], 10) if "jawOpen" in units else float("nan"),
        "jaw_open_gc_10": rms_after(units["jawOpen"]["gc"], 10) if "jawOpen" in units else float("nan"),
        "jaw_open_paper_10": rms_after(units["jawOpen"]["paper"], 10) if "jawOpen" in units else float("nan"),
        "headline": {
            key: {"removed_10": removed(r["fatpad"], 10), "removed_20": removed(r["fatpad"], 20),
                  "gc_removed_10": removed(r["gc"], 10), "paper_removed_10": removed(r["paper"], 10),
                  "paper_removed_20": removed(r["paper"], 20)}
            for key, r in headline.items()
        },
    }
    return out


def study_summary_text(sm, titles):
    pct = lambda x: f"{100 * x:.0f} %"
    lines = [
        f"- Unposed RMS removed by Fat Pad on the median unit (of {sm['units']} that move the skin): "
        f"**{pct(sm['median_removed_10'])}** after 10 drags, **{pct(sm['median_removed_20'])}** after 20 "
        f"(GC after 10: {pct(sm['gc_median_removed_10'])}; the paper's rig: {pct(sm['paper_median_removed_10'])} "
        f"after 10, {pct(sm['paper_median_removed_20'])} after 20).",
    ]
    for key, h in sm["headline"].items():
        lines.append(
            f"- {titles[key]}: Fat Pad removes **{pct(h['removed_10'])}** after 10 drags, "
            f"**{pct(h['removed_20'])}** after 20 (GC after 10: {pct(h['gc_removed_10'])}; the paper's rig: "
            f"{pct(h['paper_removed_10'])} after 10, {pct(h['paper_removed_20'])} after 20)."
        )
    lines += [
        f"- Fat Pad / GC after 10 drags on the median unit: **{sm['median_ratio_10']:.2f}**; Fat Pad better on "
        f"**{sm['better_10']} of {sm['units']}** units ({pct(sm['better_10'] / max(sm['units'], 1))}); the paper's rig: "
        f"{sm['paper_median_ratio_10']:.2f}, better on {sm['paper_better_10']}.",
        f"- `jawOpen` after 10 drags: Fat Pad **{sm['jaw_open_10'] * 1000:.2f} mm**, GC {sm['jaw_open_gc_10'] * 1000:.2f} mm "
        f"(the paper's rig {sm['jaw_open_paper_10'] * 1000:.2f} mm).",
    ]
    return "\n".join(lines)


def curve_axes(ax, r, title, legend):
    for mode, colour, label, style in (("paper", "tab:gray", "Fat Pad, paper's rig", "--"),
                                       ("fatpad", "tab:red", "Fat Pad", "-"), ("gc", "tab:blue", "plain GC", "-")):
        s = r[mode]
        xs = list(range(STUDY_DRAGS + 1))
        ys = [rms_after(s, k) * 1000 for k in xs]
        ax.plot(xs, ys, style, color=colour, label=label, lw=1.5 if style == "-" else 1.0)
        undone = [d["drag"] for d in s["curve"] if not d["kept"]]
        ax.plot(undone, [rms_after(s, k) * 1000 for k in undone], "x", color=colour, ms=4)
    ax.set_title(title, fontsize=8)
    ax.set_ylim(bottom=0)
    ax.tick_params(labelsize=6)
    if legend:
        ax.legend(fontsize=7)


def study_pictures(args, headline, titles, units):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(headline), figsize=(12, 3.0))
    for i, (ax, (key, r)) in enumerate(zip(axes, headline.items())):
        curve_axes(ax, r, titles[key], i == 0)
        ax.set_xlabel("drags", fontsize=7)
        if i == 0:
            ax.set_ylabel("RMS Hausdorff (mm)", fontsize=7)
    fig.suptitle("Scripted person: RMS to the reference against drags (x: undone drag)", fontsize=9)
    fig.tight_layout()
    fig.savefig(os.path.join(args.pictures, "study-headline.png"), dpi=72)
    plt.close(fig)
    names = [k for k, r in units.items() if r["fatpad"]["rest_rms_hausdorff"] >= NO_MOTION]
    cols = 8
    rows = (len(names) + cols - 1) // cols
    fig, axes = plt.subplots(rows, cols, figsize=(14, 1.7 * rows))
    for i, ax in enumerate(axes.flat):
        if i < len(names):
            curve_axes(ax, units[names[i]], names[i], i == 0)
        else:
            ax.set_axis_off()
    fig.suptitle("Every unit: RMS Hausdorff (mm) against drags, Fat Pad red, the paper's rig grey dashed, plain GC blue",
                 fontsize=9)
    fig.tight_layout()
    fig.savefig(os.path.join(args.pictures, "study-units.png"), dpi=60)
    plt.close(fig)


def shade_face(ax, pos, tris, heat=None, top=1.0):
    """Flat-shaded front view of a face (numpy arrays), optionally coloured by `heat` (per vertex)."""
    import matplotlib.pyplot as plt
    import numpy as np
    from matplotlib.collections import PolyCollection

    light = np.array([0.3, 0.5, 1.0]) / np.linalg.norm([0.3, 0.5, 1.0])
    tri = pos[tris]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    n /= np.linalg.norm(n, axis=1, keepdims=True) + 1e-30
    shade = np.clip(np.abs(n @ light), 0, 1) * 0.8 + 0.15
    if heat is None:
        colors = np.clip(np.stack([shade, shade * 0.8, shade * 0.7], 1), 0, 1)
    else:
        c = plt.get_cmap("turbo")(np.clip(heat[tris].mean(1) / top, 0, 1))[:, :3]
        colors = np.clip(c * (0.55 + 0.45 * shade[:, None]), 0, 1)
    order = np.argsort(tri[:, :, 2].mean(1))
    ax.add_collection(PolyCollection(tri[order][:, :, :2], facecolors=colors[order], edgecolors="none"))
    ax.set_aspect("equal")
    ax.autoscale()
    ax.set_axis_off()


def study_faces(args):
    """docs/evaluation/study-faces.png: per headline expression the reference, the default
    rig's face after the scripted person's 10 drags and the paper's rig's, with the
    per-vertex distance to the reference below each."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    rows = []
    for title, key, _ in HEADLINE:
        target = os.path.join(args.work, f"{key}.obj")
        ref, tris = read_obj(target)
        faces = {}
        for rig, name in ((args.rig, "default"), (args.rig_paper, "paper")):
            out = os.path.join(args.work, f"{key}.study10.{name}.obj")
            run([args.fatpad, "study", rig, "--target", target, "--drags", "10", "--json", "-o", out])
            faces[name] = read_obj(out)[0]
        rows.append((title, ref, tris, faces))
    fig, axes = plt.subplots(len(rows), 5, figsize=(12.5, 3.1 * len(rows)))
    for r, (title, ref, tris, faces) in enumerate(rows):
        keep = np.array([ref[t][:, 2].mean() > 0.06 for t in tris])
        t = tris[keep]
        dist = {k: np.linalg.norm(v - ref, axis=1) * 1000 for k, v in faces.items()}
        top = max(1e-3, max(d.max() for d in dist.values()))
        panels = [(f"{title}: reference", ref, None), ("default rig, 10 drags", faces["default"], None),
                  ("paper's rig, 10 drags", faces["paper"], None),
                  ("default − ref (mm)", faces["default"], dist["default"]),
                  ("paper's − ref (mm)", faces["paper"], dist["paper"])]
        for ax, (name, pos, heat) in zip(axes[r], panels):
            shade_face(ax, pos, t, heat, top)
            ax.set_title(name, fontsize=9)
        sm = plt.cm.ScalarMappable(cmap=plt.get_cmap("turbo"), norm=plt.Normalize(0, top))
        fig.colorbar(sm, ax=axes[r][3:], fraction=0.04, pad=0.02, label="vertex distance (mm)")
    fig.suptitle("The scripted person after 10 drags: the default rig and the paper's rig", fontsize=10)
    fig.savefig(os.path.join(args.pictures, "study-faces.png"), dpi=64)
    plt.close(fig)


def run_studies(args):
    titles = {key: title for title, key, _ in HEADLINE}
    headline = {}
    for title, key, units in HEADLINE:
        headline[key] = study(args, key, units)
        print("study", key, rms_after(headline[key]["fatpad"], 10), rms_after(headline[key]["gc"], 10), file=sys.stderr)
    units = {}
    for name in unit_names(args.fatpad, args.rig):
        units[name] = study(args, name, {name: 1.0})
        print("study", name, rms_after(units[name]["fatpad"], 10), rms_after(units[name]["gc"], 10), file=sys.stderr)
    return titles, headline, units


def study_section(args):
    titles, headline, units = run_studies(args)
    sm = study_summary(headline, units)
    text = {
        "STUDY_SUMMARY": study_summary_text(sm, titles),
        "STUDY_HEADLINE": "\n".join([STUDY_HEADER] + [study_row(titles[k], r) for k, r in headline.items()]),
        "STUDY_UNITS": "\n".join([STUDY_HEADER] + [study_row(f"`{k}`", r) for k, r in units.items()]),
    }
    if args.no_pictures_if_zero != "0":
        study_pictures(args, headline, titles, units)
        study_faces(args)
    return text, {"headline": headline, "units": units, "summary": sm}


def doc_tables(text):
    """{header line: {row name: cells}} of every table of a markdown text."""
    tables, cur = {}, None
    for line in text.splitlines():
        if not line.startswith("|"):
            cur = None
        elif line.startswith("| expression |"):
            cur = tables.setdefault(line, {})
        elif cur is not None and not line.startswith("|---"):
            cells = [c.strip() for c in line.strip().strip("|").split("|")]
            cur[cells[0]] = cells
    return tables


def check_doc(args):
    """Recomputes the headline rows of both tables (scripted person and best fit) and
    compares them with the document, timing columns left out. Exit 1 naming every
    stale cell. The 52 unit rows are not recomputed (too slow for a test)."""
    tables = doc_tables(open(args.check).read())
    stale = f"{args.check} is stale (run scripts/evaluate/run.sh)"
    checked = 0
    differences = []
    for header, make in ((STUDY_HEADER, lambda t, k, u: study_row(t, study(args, k, u))),
                         (HEADER, lambda t, k, u: row(t, evaluate(args, k, u)))):
        columns = [c.strip() for c in header.splitlines()[0].strip().strip("|").split("|")]
        table = tables.get(header.splitlines()[0])
        if table is None:
            sys.exit(f"{stale}: no table with the header {header.splitlines()[0]!r}")
        for title, key, units in HEADLINE:
            got = [c.strip() for c in make(title, key, units).strip().strip("|").split("|")]
            want = table.get(title)
            if want is None:
                sys.exit(f"{stale}: no row {title!r} under {columns[1:4]}...")
            for i, col in enumerate(columns):
                if col.endswith(" s"):
                    continue  # times vary from run to run
                if i >= len(want) or want[i] != got[i]:
                    differences.append(f"row {title!r}, column {col!r}: the document says "
                                       f"{want[i] if i < len(want) else None!r}, a fresh run gives {got[i]!r}")
                checked += 1
    if differences:
        sys.exit(f"{stale}: " + "; ".join(differences))
    print(f"ok: {args.check}: {checked} cells of the {len(HEADLINE)} headline rows of both tables match a fresh run "
          "(timing columns and the unit rows not checked)")


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--fatpad", required=True)
    p.add_argument("--rig", required=True)
    p.add_argument("--rig-paper", required=True,
                   help="the same face baked as the paper does: --falloff quadratic --field green --movable-falloff 0 --no-jaw")
    p.add_argument("--work", required=True)
    p.add_argument("--template")
    p.add_argument("--out")
    p.add_argument("--pictures")
    p.add_argument("--check", metavar="DOC.md", help="only recompute the headline rows and compare them with DOC.md")
    p.add_argument("--no-pictures-if-zero", default="1")
    p.add_argument("--study-only", action="store_true", help="run the study only, print its summary (JSON)")
    p.add_argument("--study-args", default="",
                   help="extra `fatpad study` arguments for the Fat Pad studies, e.g. '--reach 0.04' (with --study-only)")
    args = p.parse_args()
    HEADLINE[:] = read_headline(args.fatpad)
    os.makedirs(args.work, exist_ok=True)
    if args.check:
        check_doc(args)
        return
    if not (args.template and args.out and args.pictures):
        p.error("--template, --out and --pictures are required (unless --check)")
    os.makedirs(args.pictures, exist_ok=True)
    if args.study_only:
        titles, headline, units = run_studies(args)
        sm = study_summary(headline, units)
        json.dump({"headline": headline, "units": units, "summary": sm}, open(os.path.join(args.work, "study.json"), "w"))
        print(study_summary_text(sm, titles))
        print(json.dumps(sm, indent=1))
        return
    study_text, study_results = study_section(args)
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
    stats = {"units": 0, "moving": 0, "half": 0, "better": 0, "below_1mm": 0, "paper_better": 0, "paper_half": 0}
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
            sm = r["paper"]["rms_hausdorff"]
            stats["paper_better"] += sm < gc
            stats["paper_half"] += sm <= 0.5 * gc
        print(name, fp, gc, file=sys.stderr)
    units = "\n".join(lines)
    # The units table's rows only (not the headline expressions), as tests/evaluation/check_doc.py reads them.
    unit_results = [results[n] for n in unit_names(args.fatpad, args.rig)]
    # Rounded as the tables print them, so that the summary is the table's own median.
    fp_t = [round(r["fatpad"]["seconds"], 3) for r in unit_results]
    gc_t = [round(r["gc"]["seconds"], 2) for r in unit_results]
    summary = (
        f"Of the {stats['units']} units, {stats['moving']} move the skin (unposed RMS ≥ {NO_MOTION * 1000:.2f} mm). "
        f"On those, Fat Pad's best fit is at most half of GC's on **{stats['half']}**, better than GC's on "
        f"**{stats['better']}**, and below 1 mm on **{stats['below_1mm']}**; with the paper's rig, better "
        f"than GC's on **{stats['paper_better']}** and at most half on **{stats['paper_half']}**. "
        f"Fit time: Fat Pad median {statistics.median(fp_t):.3f} s (max {max(fp_t):.3f} s), "
        f"GC median {statistics.median(gc_t):.3f} s (max {max(gc_t):.2f} s)."
    )
    text = open(args.template).read()
    text = text.replace("{HEADLINE}", headline).replace("{UNITS}", units).replace("{SUMMARY}", summary)
    for k, v in study_text.items():
        text = text.replace("{" + k + "}", v)
    open(args.out, "w").write(text)
    json.dump(results, open(os.path.join(args.work, "results.json"), "w"), indent=1)
    json.dump(study_results, open(os.path.join(args.work, "study.json"), "w"))
    print(args.out)


if __name__ == "__main__":
    main()
