"""Wavelet codec: the seed paper's Table 1 analogue, rate–distortion against Draco, speed."""

import importlib
import os
import subprocess
import sys
import time

import numpy as np

from addon.core import compress
from addon.core.geometry_image import bake_geometry_image
from addon.core.layers import compress_surface
from addon.core.metrics import bbox_diagonal, bits_per_vertex
from addon.core.parameterize import parameterize
from addon.core.surface_distance import surface_error

from .data import load, mesh_path

NAME = "codec"
DESCRIPTION = ("progressive wavelet codec: Table 1 analogue (mse, psnr_seed, psnr, bpv at 2/5/10/20 %), "
               "rate-distortion of the remesh against Google Draco (DracoPy, level 10, 6-16 bits), speed")
TABLE1 = ("bunny.obj", "decimated-max.obj", "armadillo.obj")
RD_MESHES = ("bunny.obj", "decimated-max.obj", "fandisk.off", "armadillo.obj", "horse.ply")
OUR_KEEP = (0.25, 0.5, 1.0, 2.0, 3.5, 5.0, 8.0, 12.0, 20.0)


def ensure(package, module):
    """Import ``module``, installing ``package`` with pip first when missing (benchmark only)."""
    try:
        return importlib.import_module(module)
    except ImportError:
        subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", package], check=True)
        return importlib.import_module(module)


def draco_points(V, F, samples):
    draco = ensure("DracoPy", "DracoPy")
    d = bbox_diagonal(V)
    points = []
    for bits in range(6, 17, 2):
        data = draco.encode(V.astype(np.float32), F.astype(np.uint32), quantization_bits=bits, compression_level=10)
        mesh = draco.decode(data)
        error = surface_error(V, F, np.asarray(mesh.points, dtype=np.float64), np.asarray(mesh.faces), samples=samples)
        points.append({"bits": bits, "bytes": len(data), "bpv": bits_per_vertex(len(data), len(V)),
                       "surface_psnr": error["surface_psnr"], "d": d})
    return points


def our_points(V, F, S, samples, sizes=(129, 257, 513), quant_bits=(8, 10)):
    points = []
    for size in sizes:
        for bits in quant_bits:
            _, layers, _ = compress_surface(V, F, S, size, keep=OUR_KEEP, quant_bits=bits, samples=samples)
            points += [{"size": size, "bits": bits, "keep": l["keep"], "bytes": l["bytes"], "bpv": l["bpv"],
                        "surface_psnr": l["surface_psnr"], "psnr": l["psnr"]} for l in layers]
    return points


def targeted_points(V, F, S, samples, bpv, sizes=(129, 257, 513)):
    """Our rate control at ``bpv`` (it picks the quantizer), one layer per image size."""
    points = []
    for size in sizes:
        _, (layer,), _ = compress_surface(V, F, S, size, target_bpv=bpv, samples=samples)
        points.append({"size": size, "bits": layer["quant_bits"], "keep": None, "bytes": layer["bytes"],
                       "bpv": layer["bpv"], "surface_psnr": layer["surface_psnr"], "psnr": layer["psnr"]})
    return points


def best_within(points, budget):
    fitting = [p for p in points if p["bytes"] <= budget]
    return max(fitting, key=lambda p: p["surface_psnr"]) if fitting else None


def plot(curves, path):
    try:
        plt = ensure("matplotlib", "matplotlib.pyplot")
    except (subprocess.CalledProcessError, ImportError):
        return None
    figure, axes = plt.subplots(1, len(curves), figsize=(4 * len(curves), 3.4), squeeze=False)
    for axis, (name, ours, draco) in zip(axes[0], curves):
        for label, points, style in (("OctaWave remesh", ours, "o-"), ("Draco", draco, "s--")):
            points = sorted(points, key=lambda p: p["bpv"])
            frontier, best = [], -np.inf
            for p in points:
                if p["surface_psnr"] > best:
                    frontier.append(p)
                    best = p["surface_psnr"]
            axis.plot([p["bpv"] for p in frontier], [p["surface_psnr"] for p in frontier], style, label=label, ms=3)
        style_axis(axis, name, "bits per vertex", "surface psnr (dB)")
    return save_figure(figure, path)


def style_axis(axis, title, xlabel, ylabel):
    """The look shared by the benchmarks' rate-distortion plots."""
    axis.set_title(title)
    axis.set_xlabel(xlabel)
    axis.set_ylabel(ylabel)
    axis.set_xlim(0, 40)
    axis.grid(alpha=0.3)
    axis.legend(fontsize=7)


def save_figure(figure, path):
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    return path


def speed_rows(V, F, S):
    image = bake_geometry_image(V, F, S, 257).positions
    best_encode, best_decode = np.inf, np.inf
    for _ in range(5):
        started = time.perf_counter()
        encoded = compress.encode(V, image, 257)
        best_encode = min(best_encode, time.perf_counter() - started)
        started = time.perf_counter()
        compress.decode(encoded.data[:encoded.layer_ends[1]])
        best_decode = min(best_decode, time.perf_counter() - started)
    return [["encode 4 layers, 257²", best_encode, 0.3, "yes" if best_encode <= 0.3 else "no"],
            ["decode one layer (5 %), 257²", best_decode, 0.05, "yes" if best_decode <= 0.05 else "no"]]


def run(args):
    samples = 20_000 if args.quick else 100_000
    tables, maps = [], {}
    rows = []
    for name in TABLE1:
        V, F = load(mesh_path(args, name))
        S, _ = parameterize(V, F)
        maps[name] = (V, F, S)
        _, layers, _ = compress_surface(V, F, S, 257, samples=0)
        rows += [[name, len(V), len(F), f"{l['keep']:g}%", l["mse"], l["psnr_seed"], l["psnr"], l["bpv"], l["bytes"]]
                 for l in layers]
    tables.append({"title": "Table 1 analogue (257², geometry only, 12-bit quantizer)",
                   "columns": ["mesh", "V", "F", "kept", "mse", "psnr_seed", "psnr", "bpv", "bytes"], "rows": rows})

    V, F, S = maps["bunny.obj"]
    goal = []
    for size in (129, 257):
        for bits in (7, 8, 9, 10, 12):
            try:
                _, layers, _ = compress_surface(V, F, S, size, quant_bits=bits, target_bpv=8 * 8192 / len(V), samples=0)
            except ValueError:
                continue
            goal.append([size, bits, layers[0]["bytes"], layers[0]["bpv"], layers[0]["psnr"]])
    best = max(goal, key=lambda row: row[4])
    tables.append({"title": f"Bunny within 8 KB (goal psnr ≥ 58 dB; best {best[4]:.2f} dB at {best[0]}², {best[1]} bits)",
                   "columns": ["size", "quant bits", "bytes", "bpv", "psnr"], "rows": goal})

    rd_rows, curves = [], []
    for name in (RD_MESHES[:2] if args.quick else RD_MESHES):
        V, F, S = maps.get(name) or (lambda V, F: (V, F, parameterize(V, F)[0]))(*load(mesh_path(args, name)))
        draco = draco_points(V, F, samples)
        ours = our_points(V, F, S, samples)
        for point in draco:
            counted = point["bpv"] <= 8
            if counted:
                ours += targeted_points(V, F, S, samples, point["bpv"])
            mine = best_within(ours, point["bytes"])
            setting = mine and f"{mine['size']}² {mine['bits']}b " + (f"{mine['keep']:g}%" if mine["keep"] else "rate control")
            rd_rows.append([name, point["bits"], point["bytes"], point["bpv"], point["surface_psnr"],
                            mine["bytes"] if mine else "—", mine["surface_psnr"] if mine else "—", setting or "—",
                            ("yes" if mine and mine["surface_psnr"] > point["surface_psnr"] else "no")
                            if counted else "(above 8 bpv)"])
        curves.append((name, ours, draco))
    tables.append({"title": "Rate-distortion vs Draco: surface psnr = 20·log10(d / surface RMS), our best layer at ≤ Draco's bytes",
                   "columns": ["mesh", "Draco bits", "Draco bytes", "Draco bpv", "Draco surface psnr", "our bytes",
                               "our surface psnr", "our setting", "we beat Draco"], "rows": rd_rows})
    path = plot(curves, os.path.join(args.plots, "codec_rd.png"))
    if path:
        print(f"plot: {path}")
    V, F, S = maps["bunny.obj"]
    tables.append({"title": "Codec speed, bunny 257² (best of 5)", "columns": ["step", "seconds", "target", "met"],
                   "rows": speed_rows(V, F, S)})
    return tables
