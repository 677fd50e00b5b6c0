"""Validation speed and verdict on every shared mesh."""

import glob
import os
import time

from addon.core.validate import validate_mesh

from .data import load

NAME = "validate"
DESCRIPTION = "core validation: verdict and seconds per shared mesh"


def run(args):
    paths = sorted(glob.glob(os.path.join(args.data, "meshes", "*.*")))
    paths += sorted(glob.glob(os.path.join(args.data, "meshes", "bad_input", "*.*")))
    rows = []
    for path in paths:
        V, F = load(path)
        started = time.perf_counter()
        report = validate_mesh(V, F)
        seconds = time.perf_counter() - started
        rows.append([os.path.relpath(path, args.data), report.vertices, report.faces,
                     "accepted" if report.accepted else "refused", report.genus if report.genus is not None else "-",
                     seconds])
    return [{"title": "Validation", "columns": ["mesh", "V", "F", "verdict", "genus", "seconds"], "rows": rows}]
