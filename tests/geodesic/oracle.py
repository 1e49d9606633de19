#!/usr/bin/env python3
"""Compare fatpad's exact geodesics with pygeodesic (Kirsanov's exact MMP code).

Generates test meshes with numpy (flat jittered grid, bumpy height fields of
64², 128², 256² vertices, a grid with a square hole), writes them as OBJ files
(`v x y z`, `f a b c`, 1-based) to a temporary folder, adds any OBJ paths given on
the command line, and for each mesh computes single-source distances with
pygeodesic and with fatpad, then prints a table. Exits 1 if any distance differs
by more than 1e-4 relative (absolute floor 1e-9 x mesh size).

    python3 tests/geodesic/oracle.py [--fatpad CMD] [--bench] [--repeat N] [--keep DIR] [MESH.obj ...]
    python3 tests/geodesic/oracle.py --self-test   # the comparison alone (numpy only)

--fatpad CMD   command printing one distance per line for `CMD MESH.obj --source V`
               (default: target/release/fatpad geodesic). Until the CLI exists:
               --fatpad "target/release/deps/geodesic-<hash> --print --obj" does not fit
               the argument order, so use --fatpad "cargo bench -q -p fatpad-core
               --bench geodesic -- --print --obj".
--bench        also time both: pygeodesic in-process (median of --repeat runs of
               geodesicDistances, mesh construction excluded) and fatpad through
               `cargo bench -p fatpad-core --bench geodesic -- --obj FILE --source V
               --repeat N` (its median_ms line, GeodesicSolver::new excluded).

Needs python3, numpy and pygeodesic (python3 -m venv /tmp/venv-geo &&
/tmp/venv-geo/bin/pip install numpy pygeodesic).
"""

import argparse
import os
import shlex
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

REL_TOL = 1e-4
ABS_FLOOR = 1e-9


def grid(n, jitter, rng):
    """n x n vertices over the unit square, interior jittered by `jitter` cells."""
    h = 1.0 / (n - 1)
    j, i = np.mgrid[0:n, 0:n]
    x = i * h
    y = j * h
    interior = (i > 0) & (j > 0) & (i < n - 1) & (j < n - 1)
    x = x + interior * rng.uniform(-jitter, jitter, x.shape) * h
    y = y + interior * rng.uniform(-jitter, jitter, y.shape) * h
    V = np.stack([x.ravel(), y.ravel(), np.zeros(n * n)], axis=1)
    F = []
    for jj in range(n - 1):
        for ii in range(n - 1):
            a = jj * n + ii
            b, c, d = a + 1, a + n + 1, a + n
            if (ii + jj) % 2 == 0:
                F += [[a, b, c], [a, c, d]]
            else:
                F += [[a, b, d], [b, c, d]]
    return V, np.array(F, dtype=np.int32)


def bumpy(n, seed):
    """A face-like height field: smooth bumps of a few cm, jitter, slight noise."""
    rng = np.random.default_rng(seed)
    V, F = grid(n, 0.2, rng)
    z = np.zeros(len(V))
    for _ in range(12):
        cx, cy = rng.uniform(0, 1, 2)
        r = rng.uniform(0.08, 0.25)
        a = rng.uniform(-0.08, 0.08)
        z += a * np.exp(-((V[:, 0] - cx) ** 2 + (V[:, 1] - cy) ** 2) / r**2)
    z += rng.uniform(-0.02, 0.02, len(V)) / (n - 1)
    V[:, 2] = z
    return V, F


def with_hole(n, lo, hi):
    """Flat n x n grid with the cells [lo, hi)^2 removed; unused vertices dropped."""
    V, F = grid(n, 0.0, np.random.default_rng(0))
    cells = np.arange(len(F)) // 2
    ci, cj = cells % (n - 1), cells // (n - 1)
    keep = ~((lo <= ci) & (ci < hi) & (lo <= cj) & (cj < hi))
    F = F[keep]
    used = np.unique(F)
    remap = -np.ones(len(V), dtype=np.int64)
    remap[used] = np.arange(len(used))
    return V[used], remap[F].astype(np.int32)


def write_obj(path, V, F):
    with open(path, "w") as f:
        for v in V:
            f.write(f"v {float(v[0])!r} {float(v[1])!r} {float(v[2])!r}\n")
        for t in F:
            f.write(f"f {t[0] + 1} {t[1] + 1} {t[2] + 1}\n")


def read_obj(path):
    V, F = [], []
    with open(path) as f:
        for line in f:
            p = line.split()
            if not p:
                continue
            if p[0] == "v":
                V.append([float(c) for c in p[1:4]])
            elif p[0] == "f":
                idx = [int(t.split("/")[0]) for t in p[1:]]
                idx = [i - 1 if i > 0 else len(V) + i for i in idx]
                for k in range(1, len(idx) - 1):
                    F.append([idx[0], idx[k], idx[k + 1]])
    return np.array(V, dtype=np.float64), np.array(F, dtype=np.int32)


def central_vertex(V):
    c = 0.5 * (V.min(axis=0) + V.max(axis=0))
    return int(np.argmin(((V - c) ** 2).sum(axis=1)))


def run_fatpad(cmd, path, src):
    out = subprocess.run(shlex.split(cmd) + [path, "--source", str(src)], check=True,
                         capture_output=True, text=True).stdout
    return np.array([float(x) for x in out.split()], dtype=np.float64)


def bench_fatpad(cmd, path, src, repeat):
    out = subprocess.run(shlex.split(cmd) + ["--obj", path, "--source", str(src), "--repeat", str(repeat)],
                         check=True, capture_output=True, text=True).stdout
    for line in out.splitlines():
        if line.startswith("median_ms"):
            return float(line.split()[1]) / 1e3
    raise RuntimeError(f"no median_ms line in:\n{out}")


def compare(got, ref, size):
    """Per vertex: (bad mask, relative error). A vertex is bad unless its distance is
    within tolerance of the reference or both are infinite; NaN anywhere is bad
    (NaN compares false with everything, so "not within tolerance", never "not too
    far off")."""
    both_inf = np.isinf(ref) & np.isinf(got) & (np.sign(ref) == np.sign(got))
    diff = np.where(both_inf, 0.0, np.abs(got - ref))
    allowed = REL_TOL * np.where(np.isfinite(ref), ref, 0.0) + ABS_FLOOR * size
    bad = ~(diff <= allowed) | np.isnan(got) | np.isnan(ref)
    rel = np.where(both_inf, 0.0, diff / np.maximum(np.where(np.isfinite(ref), ref, 1.0), ABS_FLOOR * size))
    rel = np.where(np.isnan(rel), np.inf, rel)
    return bad, rel


def self_test():
    """The comparison itself: exact values pass, NaN, a lost inf and a far value fail."""
    ref = np.array([0.0, 1.0, 2.0, np.inf])
    ok, _ = compare(ref.copy(), ref, 1.0)
    assert not ok.any(), ok
    for k, v in [(1, np.nan), (3, np.nan), (3, 5.0), (2, np.inf), (1, 1.1), (0, -np.inf)]:
        got = ref.copy()
        got[k] = v
        bad, rel = compare(got, ref, 1.0)
        assert bad[k] and bad.sum() == 1, (k, v, bad)
        assert rel.max() > REL_TOL, (k, v, rel)
    print("oracle self-test: NaN, lost inf and far values are mismatches")


def main():
    if "--self-test" in sys.argv:
        self_test()
        return
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("meshes", nargs="*", help="extra OBJ files")
    ap.add_argument("--fatpad", default="target/release/fatpad geodesic")
    ap.add_argument("--bench", action="store_true")
    ap.add_argument("--bench-cmd", default="cargo bench -q -p fatpad-core --bench geodesic --")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--keep", help="write the generated OBJ files here instead of a temp dir")
    ap.add_argument("--only", help="comma-separated names of generated meshes to run")
    args = ap.parse_args()

    from pygeodesic import geodesic as pg

    tmp = args.keep or tempfile.mkdtemp(prefix="fatpad-geodesic-")
    os.makedirs(tmp, exist_ok=True)
    generated = {
        "flat_jitter_33": lambda: grid(33, 0.25, np.random.default_rng(7)),
        "hole_25": lambda: with_hole(25, 8, 16),
        "bumpy_64": lambda: bumpy(64, 1),
        "bumpy_128": lambda: bumpy(128, 2),
        "bumpy_256": lambda: bumpy(256, 3),
    }
    names = args.only.split(",") if args.only else list(generated)
    cases = []
    for name in names:
        V, F = generated[name]()
        path = os.path.join(tmp, name + ".obj")
        write_obj(path, V, F)
        cases.append((name, path))
    cases += [(os.path.basename(p), p) for p in args.meshes]

    failed = False
    header = f"{'mesh':<18}{'vertices':>9}{'max rel err':>13}{'pygeodesic s':>14}{'fatpad s':>10}{'ratio':>8}"
    print(header)
    for name, path in cases:
        V, F = read_obj(path)
        src = central_vertex(V)
        size = float(np.linalg.norm(V.max(axis=0) - V.min(axis=0)))
        algo = pg.PyGeodesicAlgorithmExact(V, F)
        ref, _ = algo.geodesicDistances(np.array([src]))
        ref = np.where(ref > 1e50, np.inf, ref)
        got = run_fatpad(args.fatpad, path, src)
        if got.shape != ref.shape:
            print(f"{name}: fatpad printed {got.shape[0]} distances, expected {ref.shape[0]}")
            failed = True
            continue
        bad, rel = compare(got, ref, size)
        worst = float(np.max(rel)) if len(rel) else 0.0
        t_pg = t_fp = float("nan")
        if args.bench:
            runs = []
            for _ in range(args.repeat):
                t = time.perf_counter()
                algo.geodesicDistances(np.array([src]))
                runs.append(time.perf_counter() - t)
            t_pg = statistics.median(runs)
            t_fp = bench_fatpad(args.bench_cmd, path, src, args.repeat)
        ratio = t_pg / t_fp if args.bench else float("nan")
        print(f"{name:<18}{len(V):>9}{worst:>13.2e}{t_pg:>14.4f}{t_fp:>10.4f}{ratio:>8.2f}", flush=True)
        if bad.any():
            failed = True
            for v in np.nonzero(bad)[0][:5]:
                print(f"  vertex {v}: fatpad {got[v]!r} pygeodesic {ref[v]!r}")
    sys.exit(1 if failed else 0)


if __name__ == "__main__":
    main()
