"""Growth: parameterize + bake + compress on generated meshes of 10k, 100k and 500k faces."""

import json
import os
import subprocess
import sys

NAME = "scale"
DESCRIPTION = "time and peak memory of parameterize, bake and compress on generated 10k/100k/500k-face meshes"
FACES = (10_000, 100_000, 500_000)
ITERATIONS = 30  # trust-region cap, so the largest case finishes in minutes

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
print(json.dumps({"faces": len(F), "vertices": len(V), "parameterize_s": parameterized - started,
                  "bake_compress_s": done - parameterized, "peak_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
                  "init_s": report["init_seconds"], "iterations": report.get("iterations", 0),
                  "optimize_s": report.get("optimize_seconds", 0.0),
                  "flips": report["flips"], "within_4x": report["within_4x"], "psnr_20": layers[-1]["psnr"],
                  "bytes": len(encoded.data)}))
"""


def run(args):
    repo = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    rows = []
    for faces in (FACES[:2] if args.quick else FACES):
        result = subprocess.run([sys.executable, "-c", CHILD, repo, str(faces), str(ITERATIONS)],
                                capture_output=True, text=True, check=True)
        r = json.loads(result.stdout.strip().splitlines()[-1])
        rest = r["parameterize_s"] - r["init_s"] - r["optimize_s"]
        rows.append([r["faces"], r["vertices"], r["parameterize_s"], r["init_s"], r["optimize_s"], r["iterations"],
                     rest, r["bake_compress_s"], r["peak_mib"], r["flips"], r["within_4x"], r["psnr_20"], r["bytes"]])
        print(f"  {r['faces']} faces: {r['parameterize_s']:.1f} s + {r['bake_compress_s']:.1f} s, {r['peak_mib']:.0f} MiB",
              flush=True)
    return [{"title": f"Scale (each size in its own process; trust region capped at {ITERATIONS} iterations; goal: 500k faces in 8 GiB)",
             "columns": ["faces", "vertices", "parameterize s", "start s", "trust region s", "iterations",
                         "energy set-up and quality s", "bake + compress s", "peak RSS MiB", "flips", "within 4×", "psnr at 20 %", "stream bytes"],
             "rows": rows}]
