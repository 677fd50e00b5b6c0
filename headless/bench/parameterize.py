"""TRSP against the Tutte/stereographic baseline on every shared genus-0 mesh, in one run."""

import time

from addon.core.bake import bake_matrix, readback_matrix
from addon.core.metrics import vertex_errors
from addon.core.parameterize import ParameterizationError, parameterize

from .data import GENUS0, load, mesh_path

NAME = "parameterize"
DESCRIPTION = ("spherical parameterization: flips, area ratio percentiles, angle distortion, "
               "257² geometry-image round-trip psnr, seconds; trsp vs conformal baseline")
COLUMNS = ["mesh", "V", "method", "flips", "|area-4π|", "within 4×", "ratio p1", "ratio p50", "ratio p99",
           "angle mean°", "angle max°", "round trip psnr dB", "iterations", "seconds", "slowest s"]
REPEATS = 3  # timing runs per mesh (this machine is shared): the best is the figure, the slowest shows the spread


def measure(V, F, method):
    """One row of figures for one mesh and method (None figures when the method fails); the
    seconds are the best and the slowest of ``REPEATS`` runs (the runs give the same map)."""
    seconds = []
    for _ in range(REPEATS):
        started = time.perf_counter()
        try:
            S, r = parameterize(V, F, method=method)
        except ParameterizationError as error:
            failed = time.perf_counter() - started
            return [method, "—", "—", "—", "—", "—", "—", "—", "—", f"failed: {error}"[:60], "—", failed, failed]
        seconds.append(time.perf_counter() - started)
    psnr = vertex_errors(V, readback_matrix(S, 257) @ (bake_matrix(S, F, 257) @ V))["psnr"]
    return [method, r["flips"], r["area_error"], r["within_4x"], r["area_ratio_p1"], r["area_ratio_p50"],
            r["area_ratio_p99"], r["angle_distortion_mean_deg"], r["angle_distortion_max_deg"], psnr,
            r.get("iterations", 0), min(seconds), max(seconds)]


def run(args):
    rows = []
    names = GENUS0[:4] if args.quick else GENUS0
    for name in names:
        V, F = load(mesh_path(args, name))
        for method in ("trsp", "conformal"):
            rows.append([name, len(V)] + measure(V, F, method))
            print(f"  {name} {method}: {rows[-1][-4]} dB, {rows[-1][-2]:.2f} s (slowest {rows[-1][-1]:.2f} s)", flush=True)
    return [{"title": f"Spherical parameterization (257² octahedral round trip; seconds: best of {REPEATS} runs, "
                      "and the slowest)", "columns": COLUMNS, "rows": rows}]
