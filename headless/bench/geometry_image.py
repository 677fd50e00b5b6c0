"""Geometry images on every shared genus-0 mesh: round trip, remesh surface error, speed."""

import time

import numpy as np

from addon.core.bake import bake_matrix, readback_matrix
from addon.core.geometry_image import bake_geometry_image
from addon.core.parameterize import parameterize
from addon.core.remesh import remesh
from addon.core.surface_distance import surface_error
from addon.core.validate import validate_mesh

from .data import GENUS0, load, mesh_path

NAME = "geometry_image"
DESCRIPTION = ("octahedral geometry images: vertex round-trip psnr, remesh symmetric RMS / d and Hausdorff / d "
               "(100k area-uniform samples per surface), remesh validity, and bake speed")
SIZES = (129, 257, 513)


def _best_of(repeats, action):
    best = np.inf
    for _ in range(repeats):
        started = time.perf_counter()
        action()
        best = min(best, time.perf_counter() - started)
    return best


def speed_rows(V, F, S):
    """Build B and R, bake one more layer, write the image datablock: seconds (best of 5)."""
    rows = [["build B and R, 257²", _best_of(5, lambda: (bake_matrix(S, F, 257), readback_matrix(S, 257))), 0.5]]
    B = bake_matrix(S, F, 257)
    layer = V + 0.01
    rows.append(["bake one layer with prebuilt B", _best_of(5, lambda: B @ layer), 0.005])
    try:
        from addon.blender.mesh_bridge import write_float_image

        rgba = np.column_stack([B @ V, np.ones(257 * 257)])
        rows.append(["write image datablock (pack)", _best_of(5, lambda: write_float_image("OW bench", 257, rgba)), 0.02])
    except ImportError:  # no bpy in this interpreter
        pass
    return [[name, seconds, target, "yes" if seconds <= target else "no"] for name, seconds, target in rows]


def run(args):
    rows, speed = [], []
    names = GENUS0[:4] if args.quick else GENUS0
    for name in names:
        V, F = load(mesh_path(args, name))
        S, report = parameterize(V, F)
        for size in SIZES:
            image = bake_geometry_image(V, F, S, size)
            R, RF = remesh(image.positions, size)
            closed = validate_mesh(R, RF).accepted
            error = surface_error(V, F, R, RF, samples=100_000)
            rows.append([name, len(V), size, image.report["psnr"], error["rms_over_d"], error["hausdorff_over_d"],
                         error["surface_psnr"], "yes" if closed else "NO"])
            print(f"  {name} {size}²: {image.report['psnr']:.2f} dB, remesh rms/d {error['rms_over_d']:.2e}", flush=True)
        if name == "armadillo.obj":
            speed = speed_rows(V, F, S)
    tables = [{"title": "Geometry images (remesh error from 100k samples per surface)",
               "columns": ["mesh", "V", "size", "vertex round trip psnr dB", "remesh RMS / d", "remesh Hausdorff / d",
                           "remesh surface psnr dB", "remesh closed genus 0"], "rows": rows}]
    if speed:
        tables.append({"title": "Bake speed, armadillo (best of 5)",
                       "columns": ["step", "seconds", "target", "met"], "rows": speed})
    return tables
