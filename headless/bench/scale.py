"""Growth: parameterize + bake + compress on generated meshes of 10k, 100k and 500k faces."""

import json
import os
import subprocess
import sys

import numpy as np

from addon.core import multigrid

NAME = "scale"
DESCRIPTION = "time and peak memory of parameterize, bake and compress on generated 10k/100k/500k-face meshes"
FACES = (10_000, 100_000, 500_000)
ITERATIONS = 30  # trust-region cap, so the largest case finishes in minutes
REPEATS = 3  # runs per size (this machine's speed drifts by 20–60 % between minutes)

CHILD = r"""
import json, resource, sys, time
import numpy as np
sys.path.insert(0, sys.argv[1])
from addon.core.parameterize import parameterize
from addon.core.layers import compress_surface

faces, iterations = int(sys.argv[2]), int(sys.argv[3])
rings = int(round((faces / 4) ** 0.5))
segments = max(3, int(round(faces / (2 * rings))))
theta = np.linspace(0, np.pi, rings + 1)[1:-1]
phi = np.linspace(0, 2 * np.pi, segments, endpoint=False)
T, P = np.meshgrid(theta, phi, indexing="ij")
radius = 1 + 0.1 * np.sin(5 * T) * np.sin(4 * P)
V = np.stack([radius * np.sin(T) * np.cos(P), radius * np.sin(T) * np.sin(P), radius * np.cos(T)], -1).reshape(-1, 3)
V = np.vstack([[0, 0, 1], V, [0, 0, -1]])
idx = lambda r, s: 1 + r * segments + s % segments
F = []
s = np.arange(segments)
F.append(np.stack([np.zeros(segments, int), idx(0, s), idx(0, s + 1)], 1))
for r in range(rings - 2):
    F.append(np.stack([idx(r, s), idx(r + 1, s), idx(r + 1, s + 1)], 1))
    F.append(np.stack([idx(r, s), idx(r + 1, s + 1), idx(r, s + 1)], 1))
south = len(V) - 1
F.append(np.stack([np.full(segments, south), idx(rings - 2, s + 1), idx(rings - 2, s)], 1))
F = np.concatenate(F)
started = time.perf_counter()
S, report = parameterize(V, F, max_iterations=iterations)
parameterized = time.perf_counter()
encoded, layers, _ = compress_surface(V, F, S, 257, samples=0)
done = time.perf_counter()
peak_mib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024

# The start's solver choice: one Tutte system (uniform weights, one face pinned) both ways.
from addon.core.multigrid import MultigridSolver
from addon.core.sparse_spd import spd_solver
from addon.core.spherical_init import TutteSolver
corners = np.array([[1.0, 0.0], [-0.5, 0.75 ** 0.5], [-0.5, -0.75 ** 0.5]])
tutte_system = TutteSolver(F, len(V), F[0], corners)
L_free, rhs = tutte_system.system(np.ones(len(tutte_system.table.edges)))
tutte = [time.perf_counter()]
X_direct = spd_solver(L_free)(rhs)
tutte.append(time.perf_counter())
multigrid = MultigridSolver(L_free)
tutte.append(time.perf_counter())
X = multigrid.solve(rhs)
tutte.append(time.perf_counter())
print(json.dumps({"faces": len(F), "vertices": len(V), "parameterize_s": parameterized - started,
                  "bake_compress_s": done - parameterized, "init_s": report["init_seconds"],
                  "optimize_s": report.get("optimize_seconds", 0.0), "iterations": report.get("iterations", 0),
                  "peak_mib": peak_mib, "tutte_unknowns": len(tutte_system.free), "tutte_factorization_s": tutte[1] - tutte[0],
                  "tutte_setup_s": tutte[2] - tutte[1], "tutte_cg_s": tutte[3] - tutte[2],
                  "tutte_iterations": multigrid.iterations, "tutte_difference": float(np.abs(X - X_direct).max()),
                  "flips": report["flips"], "within_4x": report["within_4x"], "psnr_20": layers[-1]["psnr"],
                  "bytes": len(encoded.data)}))
"""


FIRST_TOUCH = r"""
import time, numpy as np
started = time.perf_counter()
np.ones(2 ** 25)  # 256 MiB the process has never touched
print(time.perf_counter() - started)
"""


def growth_rows(sizes):
    """Time ratios between consecutive sizes next to the n log n ratio they must not exceed."""
    rows = []
    for a, b in zip(sizes, sizes[1:]):
        n_log_n = b["faces"] * np.log(b["faces"]) / (a["faces"] * np.log(a["faces"]))
        for label, key in (("parameterize", "parameterize_s"), ("start", "init_s"),
                           ("trust region ÷ iterations (incl. its set-up)", "per_iteration_s"), ("bake + compress", "bake_compress_s")):
            ratio = b[key] / a[key]
            rows.append([f"{a['faces']:,} → {b['faces']:,}", label, ratio, n_log_n, "yes" if ratio <= n_log_n else "no"])
    return rows


def run(args):
    repo = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    touch = float(subprocess.run([sys.executable, "-c", FIRST_TOUCH], capture_output=True, text=True,
                                 check=True).stdout.strip())
    print(f"  this machine maps fresh memory at {256 / touch:.0f} MiB/s", flush=True)
    runs = {faces: [] for faces in (FACES[:2] if args.quick else FACES)}
    for _ in range(REPEATS):  # round robin, so a slow spell of the machine falls on every size
        for faces, done in runs.items():
            result = subprocess.run([sys.executable, "-c", CHILD, repo, str(faces), str(ITERATIONS)],
                                    capture_output=True, text=True, check=True)
            done.append(json.loads(result.stdout.strip().splitlines()[-1]))
    rows, sizes = [], []
    for done in runs.values():
        r = min(done, key=lambda run: run["parameterize_s"] + run["bake_compress_s"])
        r["per_iteration_s"] = r["optimize_s"] / max(r["iterations"], 1)
        sizes.append(r)
        rest = r["parameterize_s"] - r["init_s"] - r["optimize_s"]
        slowest = max(run["parameterize_s"] for run in done)
        rows.append([r["faces"], r["vertices"], r["parameterize_s"], slowest, r["init_s"], r["optimize_s"],
                     r["iterations"], rest, r["bake_compress_s"], r["peak_mib"], r["flips"], r["within_4x"],
                     r["psnr_20"], r["bytes"]])
        print(f"  {r['faces']} faces: {r['parameterize_s']:.1f} s (slowest {slowest:.1f}) + {r['bake_compress_s']:.1f} s, "
              f"{r['peak_mib']:.0f} MiB", flush=True)
    return [{"title": f"Scale (each size in its own process, best of {REPEATS} by parameterize + bake + compress; trust region capped at {ITERATIONS} iterations; this "
                      f"machine maps fresh memory at {256 / touch:.0f} MiB/s; goal: 500k faces in 8 GiB)",
             "columns": ["faces", "vertices", "parameterize s", "slowest s", "start s", "trust region s",
                         "iterations", "energy set-up, crowded spots and quality s", "bake + compress s", "peak RSS MiB", "flips",
                         "within 4×", "psnr at 20 %", "stream bytes"],
             "rows": rows},
            {"title": "Growth between sizes (goal: no step worse than O(n log n) in practice)",
             "columns": ["faces", "step", "time ratio", "n log n ratio", "within"],
             "rows": growth_rows(sizes)},
            {"title": f"The start's Tutte solve (uniform weights, one face pinned), best of {REPEATS}: SuperLU "
                      f"against multigrid-preconditioned CG (the start takes multigrid above "
                      f"{multigrid.WORTH_IT_ABOVE:,} unknowns)",
             "columns": ["faces", "unknowns", "factorization s", "multigrid set-up s", "CG s", "CG iterations",
                         "multigrid ÷ factorization", "largest difference"],
             "rows": [tutte_row(done) for done in runs.values()]}]


def tutte_row(done):
    """One size's Tutte comparison, each time the best of the runs."""
    best = {key: min(run[key] for run in done) for key in ("tutte_factorization_s", "tutte_setup_s", "tutte_cg_s")}
    return [done[0]["faces"], done[0]["tutte_unknowns"], best["tutte_factorization_s"], best["tutte_setup_s"],
            best["tutte_cg_s"], max(run["tutte_iterations"] for run in done),
            (best["tutte_setup_s"] + best["tutte_cg_s"]) / best["tutte_factorization_s"],
            max(run["tutte_difference"] for run in done)]
