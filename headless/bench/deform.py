"""Deformation: the wavelet network against single-family networks and a Gaussian RBF network,
handle editing against Blender's Laplacian Deform modifier on the cactus ground truth, speed."""

import os
import time

import numpy as np

from addon.core.deform import HandleDeformer
from addon.core.metrics import bbox_diagonal
from addon.core.mother_wavelets import FAMILIES
from addon.core.wavelet_network import farthest_points, fit_network

from .data import load
from .sequence import sequence_frames

DESCRIPTION = ("wavelet networks (multi-library vs single family vs Gaussian RBF, equal units) on standard test "
               "functions; cactus poses from farthest-point handles, ours vs Blender's Laplacian Deform (Repeat 3); "
               "speed on the armadillo")
HANDLE_FRACTIONS = (0.02, 0.005)
ROTATION_ITERATIONS = 10


def zhang_1d(x):
    """The piecewise test function of Zhang & Benveniste (1992) on [−10, 10]."""
    x = x[:, 0]
    return np.where(x < -2, -2.186 * x - 12.864,
                    np.where(x < 0, 4.246 * x, 10 * np.exp(-0.05 * x - 0.5) * np.sin((0.03 * x + 0.7) * x)))


TEST_FUNCTIONS = (
    ("Zhang piecewise 1D", 1, (-10, 10), zhang_1d),
    ("sinc 1D", 1, (-10, 10), lambda X: np.sinc(X[:, 0] / np.pi)),
    ("Zhang (x²−y²)·sin(x/2) 2D", 2, (-10, 10), lambda X: (X[:, 0] ** 2 - X[:, 1] ** 2) * np.sin(0.5 * X[:, 0])),
    ("radial sinc 2D", 2, (-10, 10), lambda X: np.sinc(np.hypot(X[:, 0], X[:, 1]) / np.pi)),
)


CONVERGED = 1500  # Levenberg–Marquardt iterations for the trained-to-convergence comparison


def network_rows(units=15, iterations=60):
    rng = np.random.default_rng(0)
    rows, wins = [], 0
    for name, dim, (lo, hi), f in TEST_FUNCTIONS:
        X = rng.uniform(lo, hi, (200 if dim == 1 else 400, dim))
        grid = np.linspace(lo, hi, 400 if dim == 1 else 60)
        Xt = grid[:, None] if dim == 1 else np.stack(np.meshgrid(grid, grid), -1).reshape(-1, 2)
        Y, Yt = f(X), f(Xt)
        errors = {}
        for label, families in [("multi-library", FAMILIES)] + [(fam, (fam,)) for fam in FAMILIES] + [
                ("Gaussian RBF", ("gaussian",))]:
            network = fit_network(X, Y, units=units, families=families, iterations=iterations)
            errors[label] = float(np.sqrt(np.mean((network(Xt)[:, 0] - Yt) ** 2)))
            if label == "multi-library":
                table2 = ", ".join(f"{k} {v}" for k, v in network.report["units_per_family"].items() if v)
                seconds = network.report["seconds"]
        best_other = min(v for k, v in errors.items() if k != "multi-library")
        won = errors["multi-library"] < best_other
        wins += won
        rows.append([name, units, errors["multi-library"], min((v, k) for k, v in errors.items() if k in FAMILIES)[1],
                     min(v for k, v in errors.items() if k in FAMILIES), errors["Gaussian RBF"], table2, seconds,
                     "yes" if won else "no"])
    return rows, wins


def blender_laplacian_deform(V, F, handles, targets, repeat=3):
    """Blender's Laplacian Deform modifier with the handles as anchors moved by a shape key."""
    import bpy

    from addon.blender import mesh_bridge

    bpy.ops.wm.read_homefile(use_empty=True)
    obj = mesh_bridge.new_mesh_object(bpy.context, "anchored", V, F)
    group = obj.vertex_groups.new(name="anchors")
    group.add([int(i) for i in handles], 1.0, "REPLACE")
    moved = V.copy()
    moved[handles] = targets
    key = mesh_bridge.write_shape_key(obj, "targets", moved)
    modifier = obj.modifiers.new("Laplacian", "LAPLACIANDEFORM")
    modifier.vertex_group, modifier.iterations = "anchors", repeat
    with bpy.context.temp_override(object=obj, active_object=obj):
        bpy.ops.object.laplaciandeform_bind(modifier=modifier.name)
    key.value = 1.0
    return mesh_bridge.mesh_arrays(obj, bpy.context.evaluated_depsgraph_get())[0]


def ground_truth_tables(args):
    frames, F = sequence_frames(os.path.join(args.data, "sequences", "cactus"))
    rest, d = frames[0], bbox_diagonal(frames[0])
    poses = range(1, 4 if args.quick else len(frames))
    tables, summary = [], []
    for fraction in HANDLE_FRACTIONS:
        handles = farthest_points(rest, int(round(fraction * len(rest))))
        rows = []
        for k in poses:
            errors = {}
            for label, units in (("network", 15), ("identity", 0)):
                deformer = HandleDeformer(rest, F, handles, frames[k][handles], roi_radius=1.0, units=units,
                                          rotation_iterations=ROTATION_ITERATIONS)
                X, _ = deformer.layer(1.0)
                errors[label] = 100 * np.sqrt(np.mean(np.sum((X - frames[k]) ** 2, axis=1))) / d
                if units:
                    start = deformer.start
            blender = blender_laplacian_deform(rest, F, handles, frames[k][handles])
            errors["blender"] = 100 * np.sqrt(np.mean(np.sum((blender - frames[k]) ** 2, axis=1))) / d
            rows.append([k, errors["network"], start, errors["identity"], errors["blender"],
                         "yes" if errors["network"] < errors["blender"] else "no"])
        tables.append({"title": f"Cactus poses, {len(handles)} handles ({100 * fraction:g} % of the vertices, "
                                f"farthest-point), RMS vertex error / d in %",
                       "columns": ["pose", "ours (default)", "start chosen", "ours (no network)",
                                   "Blender Laplacian Deform", "ours lower"], "rows": rows})
        blender_median = float(np.median([r[4] for r in rows]))
        for column, label in ((1, "default: network, start by energy"), (3, "no network")):
            median = float(np.median([r[column] for r in rows]))
            wins = float(np.mean([r[column] < r[4] for r in rows]))
            summary.append([f"{100 * fraction:g} %", f"ours ({label})", median, blender_median, median / blender_median,
                            100 * wins, "yes" if wins >= 0.8 and median <= 0.8 * blender_median else "no"])
    tables.append({"title": f"Ground-truth goal: lower than Blender on ≥ 80 % of poses and median ≤ 0.8× "
                            f"({ROTATION_ITERATIONS} rotation iterations)",
                   "columns": ["handles", "method", "median %", "Blender median %", "ratio", "poses won %", "met"],
                   "rows": summary})
    return tables


def speed_rows(args):
    V, F = load(os.path.join(args.data, "meshes", "armadillo.obj"))
    d = bbox_diagonal(V)
    handles = farthest_points(V, 200)
    height = (V[handles, 1] - V[:, 1].min()) / np.ptp(V[:, 1])
    targets = V[handles] + np.outer(height ** 2, [0.15 * d, 0.0, 0.05 * d])
    started = time.perf_counter()
    deformer = HandleDeformer(V, F, handles, targets, roi_radius=1.0, rotation_iterations=ROTATION_ITERATIONS)
    setup = time.perf_counter() - started
    layers = [deformer.layer(k / 5)[1]["seconds"] for k in range(1, 6)]
    rng = np.random.default_rng(1)
    X = rng.uniform(-1, 1, (200, 3))
    Y = np.column_stack([np.sin(2 * X[:, 0]) * X[:, 1], np.exp(-X[:, 2] ** 2), X[:, 0] * X[:, 1] * X[:, 2]])
    training = min(fit_network(X, Y, units=15).report["seconds"] for _ in range(3))
    return [["setup (network, factorization), 14,587 vertices", setup, "—", "—"],
            ["one layer after the first (max of 4)", max(layers[1:]), 1.0, "yes" if max(layers[1:]) <= 1.0 else "no"],
            ["network training, 15 units, 200 points, 3→3 (best of 3)", training, 1.0,
             "yes" if training <= 1.0 else "no"]]


def morph_rows(args, poses=(3, 5, 9, 12)):
    """Mode 2: cactus pose 0 onto a 65² remesh of pose k, with 2 % farthest-point feature pairs."""
    from scipy.spatial import cKDTree

    from addon.core.geometry_image import bake_geometry_image
    from addon.core.morph import Morpher
    from addon.core.parameterize import ParameterizationError, parameterize
    from addon.core.remesh import remesh
    from addon.core.surface_distance import surface_error

    frames, F = sequence_frames(os.path.join(args.data, "sequences", "cactus"))
    rest, d = frames[0], bbox_diagonal(frames[0])
    S, _ = parameterize(rest, F)
    features = farthest_points(rest, int(round(0.02 * len(rest))))
    rows = []
    for k in poses[:1] if args.quick else poses:
        try:
            S_k, _ = parameterize(frames[k], F)
            RV, RF = remesh(bake_geometry_image(frames[k], F, S_k, 65).positions, 65)
            S_r, _ = parameterize(RV, RF)
        except ParameterizationError as error:
            rows.append([k, "—", "—", "—", "—", f"parameterization failed: {error}"])
            continue
        partners = cKDTree(RV).query(frames[k][features])[1]
        for units in (15, 0):
            started = time.perf_counter()
            X, report = Morpher(rest, F, S, RV, RF, S_r, features, partners, units=units).layer(1.0)
            surface = surface_error(X, F, RV, RF, samples=20_000 if args.quick else 100_000)
            rows.append([k, len(RV), "network" if units else "rotation only",
                         100 * np.sqrt(np.mean(np.sum((X - frames[k]) ** 2, axis=1))) / d,
                         surface["rms_over_d"], f"{time.perf_counter() - started:.1f} s"])
    return rows


def run(args):
    columns = ["function", "units", "multi-library", "best single family", "its error", "Gaussian RBF",
               "units per family (Table 2)", "training s", "multi-library lowest"]
    tables = []
    for iterations, how in ((60, "the default 60 Levenberg–Marquardt iterations"),
                            (CONVERGED, f"trained to convergence ({CONVERGED} iterations at most)")):
        if iterations == CONVERGED and args.quick:
            continue
        rows, wins = network_rows(iterations=iterations)
        tables.append({"title": f"Wavelet networks, 15 hidden units each, {how}, test-grid RMS error "
                                f"(multi-library lowest on {wins} of {len(rows)})", "columns": columns, "rows": rows})
    tables += ground_truth_tables(args)
    tables.append({"title": "Mode 2: cactus pose 0 morphed onto a 65² remesh of pose k (105 feature pairs: "
                            "farthest-point vertices and the remesh vertices nearest their true positions)",
                   "columns": ["pose", "remesh vertices", "warp", "vertex error vs true pose / d %",
                               "surface RMS to the remesh / d", "time"], "rows": morph_rows(args)})
    tables.append({"title": "Deformation speed", "columns": ["step", "seconds", "target", "met"],
                   "rows": speed_rows(args)})
    return tables
