"""Growth: parameterize + bake + compress on generated meshes of 10k, 100k and 500k faces.

Two families of the same bumpy surface: a UV sphere, whose polar triangles get thinner as it
gets finer (so the optimizer's task changes with the size too), and a geodesic sphere, whose
triangles keep their shape at every size.
"""

import json
import os
import subprocess
import sys

import numpy as np

from addon.core import multigrid

from .shapes import icosahedron

NAME = "scale"
DESCRIPTION = ("time and peak memory of parameterize, bake and compress on generated 10k/100k/500k-face meshes "
               "(UV and geodesic spheres)")
FACES = (10_000, 100_000, 500_000)
ITERATIONS = 30  # trust-region cap, so the largest case finishes in minutes
REPEATS = 3  # runs per size (this machine's speed drifts by 20–60 % between minutes)

BUMPS = (0.1, 5, 4)  # radius 1 + a·sin(kθ)·sin(lφ)


def bumpy(theta, phi):
    """Points (n, 3) of the bumpy surface at polar angles ``theta`` (n,) and azimuths ``phi`` (n,):
    the same surface for every family and size."""
    a, k, l = BUMPS
    radius = 1 + a * np.sin(k * theta) * np.sin(l * phi)
    return np.stack([radius * np.sin(theta) * np.cos(phi), radius * np.sin(theta) * np.sin(phi),
                     radius * np.cos(theta)], -1)


def uv_sphere(faces):
    """Latitude–longitude sphere of about ``faces`` faces: rings × 2·rings quads, fans at the poles.
    Its polar triangles get thinner as it gets finer (aspect about rings / π)."""
    rings = int(round((faces / 4) ** 0.5))
    segments = max(3, int(round(faces / (2 * rings))))
    theta = np.linspace(0, np.pi, rings + 1)[1:-1]
    phi = np.linspace(0, 2 * np.pi, segments, endpoint=False)
    V = np.vstack([[0.0, 0.0, 1.0], bumpy(*np.meshgrid(theta, phi, indexing="ij")).reshape(-1, 3), [0.0, 0.0, -1.0]])
    r, s = np.meshgrid(np.arange(rings - 2), np.arange(segments), indexing="ij")

    def index(r, s):
        return 1 + r * segments + s % segments

    quads = np.stack([np.stack([index(r, s), index(r + 1, s), index(r + 1, s + 1)], -1),
                      np.stack([index(r, s), index(r + 1, s + 1), index(r, s + 1)], -1)], axis=1)
    s = np.arange(segments)
    F = np.concatenate([np.stack([np.zeros(segments, int), index(0, s), index(0, s + 1)], 1), quads.reshape(-1, 3),
                        np.stack([np.full(segments, len(V) - 1), index(rings - 2, s + 1), index(rings - 2, s)], 1)])
    return V, F


def geodesic_sphere(faces):
    """Icosahedron with each face cut into ν² triangles (class I geodesic sphere, 20ν² faces,
    ν nearest to ``faces``): every triangle has nearly the same shape at every size."""
    C, T = icosahedron()
    nu = max(1, int(round((faces / 20) ** 0.5)))
    i, j = np.nonzero(np.add.outer(np.arange(nu + 1), np.arange(nu + 1)) <= nu)
    point = np.full((nu + 1, nu + 1), -1)
    point[i, j] = np.arange(len(i))
    # each grid point as integer weights of the 12 corners, so points on shared edges coincide exactly
    weights = np.zeros((len(T), len(i), 12), dtype=np.int64)
    rows = np.arange(len(T))[:, None]
    for corner, w in enumerate((nu - i - j, i, j)):
        weights[rows, np.arange(len(i)), T[:, corner][:, None]] += w
    keys, vertex = np.unique(weights.reshape(-1, 12), axis=0, return_inverse=True)
    V = keys @ C
    a, b = np.nonzero(np.add.outer(np.arange(nu), np.arange(nu)) <= nu - 1)
    down = a + b <= nu - 2
    grid = np.concatenate([np.stack([point[a, b], point[a + 1, b], point[a, b + 1]], 1),
                           np.stack([point[a + 1, b], point[a + 1, b + 1], point[a, b + 1]], 1)[down]])
    F = vertex.reshape(len(T), -1)[:, grid].reshape(-1, 3)
    V = V / np.linalg.norm(V, axis=1, keepdims=True)
    return bumpy(np.arccos(np.clip(V[:, 2], -1.0, 1.0)), np.arctan2(V[:, 1], V[:, 0])), F


MESHES = {"uv": uv_sphere, "geodesic": geodesic_sphere}
FAMILIES = {"uv": "bumpy UV sphere", "geodesic": "bumpy geodesic sphere"}

CHILD = r"""
import json, resource, sys, time
import numpy as np
sys.path.insert(0, sys.argv[1])
from addon.core.parameterize import parameterize
from addon.core.layers import compress_surface
from headless.bench.scale import MESHES

family, faces, iterations = sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
V, F = MESHES[family](faces)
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


STEPS = (("parameterize", "parameterize_s"), ("start", "init_s"),
         ("trust region ÷ iterations (incl. its set-up)", "per_iteration_s"), ("bake + compress", "bake_compress_s"))


def growth_exponent(faces, seconds):
    """Least-squares slope of log time against log faces: time grows like faces^slope."""
    return float(np.polyfit(np.log(faces), np.log(seconds), 1)[0])


def growth_rows(family, sizes):
    """Time ratios between consecutive sizes next to the n log n ratio, then the growth exponent
    fitted over every size next to n log n's over the same sizes."""
    rows = []
    for a, b in zip(sizes, sizes[1:]):
        n_log_n = b["faces"] * np.log(b["faces"]) / (a["faces"] * np.log(a["faces"]))
        for label, key in STEPS:
            ratio = b[key] / a[key]
            rows.append([family, f"{a['faces']:,} → {b['faces']:,}", label, f"×{ratio:.2f}", f"×{n_log_n:.2f}",
                         "yes" if ratio <= n_log_n else "no"])
    if len(sizes) > 2:
        faces = np.array([size["faces"] for size in sizes], dtype=np.float64)
        n_log_n = growth_exponent(faces, faces * np.log(faces))
        for label, key in STEPS:
            exponent = growth_exponent(faces, [size[key] for size in sizes])
            rows.append([family, f"fit {int(faces[0]):,} … {int(faces[-1]):,}", label, f"n^{exponent:.2f}",
                         f"n^{n_log_n:.2f}", "yes" if exponent <= n_log_n else "no"])
    return rows


def run(args):
    repo = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    touch = float(subprocess.run([sys.executable, "-c", FIRST_TOUCH], capture_output=True, text=True,
                                 check=True).stdout.strip())
    print(f"  this machine maps fresh memory at {256 / touch:.0f} MiB/s", flush=True)
    cases = [(family, faces) for family in MESHES for faces in (FACES[:2] if args.quick else FACES)]
    runs = {case: [] for case in cases}
    for _ in range(REPEATS):  # round robin, so a slow spell of the machine falls on every size
        for (family, faces), done in runs.items():
            result = subprocess.run([sys.executable, "-c", CHILD, repo, family, str(faces), str(ITERATIONS)],
                                    capture_output=True, text=True, check=True)
            done.append(json.loads(result.stdout.strip().splitlines()[-1]))
    rows, growth = [], []
    for family in MESHES:
        sizes = []
        for (case_family, _), done in runs.items():
            if case_family != family:
                continue
            r = min(done, key=lambda run: run["parameterize_s"] + run["bake_compress_s"])
            r["per_iteration_s"] = r["optimize_s"] / max(r["iterations"], 1)
            sizes.append(r)
            rest = r["parameterize_s"] - r["init_s"] - r["optimize_s"]
            slowest = max(run["parameterize_s"] for run in done)
            rows.append([FAMILIES[family], r["faces"], r["vertices"], r["parameterize_s"], slowest, r["init_s"],
                         r["optimize_s"], r["iterations"], rest, r["bake_compress_s"], r["peak_mib"], r["flips"],
                         r["within_4x"], r["psnr_20"], r["bytes"]])
            print(f"  {FAMILIES[family]}, {r['faces']} faces: {r['parameterize_s']:.1f} s (slowest {slowest:.1f}) + "
                  f"{r['bake_compress_s']:.1f} s, {r['peak_mib']:.0f} MiB", flush=True)
        growth += growth_rows(FAMILIES[family], sizes)
    return [{"title": f"Scale (each size in its own process, best of {REPEATS} by parameterize + bake + compress; trust region capped at {ITERATIONS} iterations; this "
                      f"machine maps fresh memory at {256 / touch:.0f} MiB/s; goal: 500k faces in 8 GiB)",
             "columns": ["mesh", "faces", "vertices", "parameterize s", "slowest s", "start s", "trust region s",
                         "iterations", "energy set-up, crowded spots and quality s", "bake + compress s", "peak RSS MiB", "flips",
                         "within 4×", "psnr at 20 %", "stream bytes"],
             "rows": rows},
            {"title": "Growth between sizes and over all sizes (goal: no step worse than O(n log n) in practice)",
             "columns": ["mesh", "faces", "step", "growth", "n log n", "within"],
             "rows": growth},
            {"title": f"The start's Tutte solve (uniform weights, one face pinned), best of {REPEATS}: SuperLU "
                      f"against multigrid-preconditioned CG (the start takes multigrid above "
                      f"{multigrid.WORTH_IT_ABOVE:,} unknowns)",
             "columns": ["mesh", "faces", "unknowns", "factorization s", "multigrid set-up s", "CG s", "CG iterations",
                         "multigrid ÷ factorization", "largest difference"],
             "rows": [[FAMILIES[family]] + tutte_row(done) for (family, _), done in runs.items()]}]


def tutte_row(done):
    """One size's Tutte comparison, each time the best of the runs."""
    best = {key: min(run[key] for run in done) for key in ("tutte_factorization_s", "tutte_setup_s", "tutte_cg_s")}
    return [done[0]["faces"], done[0]["tutte_unknowns"], best["tutte_factorization_s"], best["tutte_setup_s"],
            best["tutte_cg_s"], max(run["tutte_iterations"] for run in done),
            (best["tutte_setup_s"] + best["tutte_cg_s"]) / best["tutte_factorization_s"],
            max(run["tutte_difference"] for run in done)]
