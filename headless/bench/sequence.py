"""Sequence compression against Draco per frame, PCA and gltfpack, on the shared sequences."""

import os
import re
import time

import numpy as np

from addon.core import sequence_codec, sequence_handles
from addon.core.metrics import bbox_diagonal, bits_per_vertex_frame, sequence_errors
from addon.core.parameterize import parameterize
from addon.core.sequence import compress_sequence, sequence_encoder

from .codec import ensure, save_figure, style_axis
from .data import decimated, load
from .gltfpack import gltfpack_point
from .pca import pca_points

DESCRIPTION = ("multi-layer sequence coding (inter and intra) vs Draco per frame (DracoPy, level 10, preserve-order "
               "decode for the error), PCA (Alexa–Müller) and Blender glTF morph targets through gltfpack -cc; speed")
SEQUENCES = ("elastic-cow", "cactus")
OUR_PSNR = (45.0, 50.0, 55.0, 60.0, 65.0, 70.0, 75.0, 80.0)
DRACO_BITS = (6, 7, 8, 9, 10, 11, 12, 14)


def sequence_frames(folder):
    """Every frame file of ``folder`` in numeric order, as (T, n, 3) and the faces of the first."""
    names = sorted(os.listdir(folder), key=lambda n: int(re.findall(r"\d+", n)[-1]))
    meshes = [load(os.path.join(folder, name)) for name in names]
    return np.stack([V for V, _ in meshes]), meshes[0][1]


def draco_points(frames, F):
    """Draco per frame: bytes of the default (reordering) encoding; error of the same quantization."""
    draco = ensure("DracoPy", "DracoPy")
    points = []
    for bits in DRACO_BITS:
        total, decoded = 0, []
        for V in frames:
            data = draco.encode(V.astype(np.float32), F.astype(np.uint32), quantization_bits=bits, compression_level=10)
            total += len(data)
            ordered = draco.decode(draco.encode(V.astype(np.float32), F.astype(np.uint32), quantization_bits=bits,
                                                compression_level=10, preserve_order=True))
            decoded.append(np.asarray(ordered.points, dtype=np.float64).reshape(-1, 3))
        errors = sequence_errors(frames, np.stack(decoded))
        points.append({"peer": f"Draco {bits}-bit", "bits": bits, "bytes": total,
                       "bpvf": bits_per_vertex_frame(total, frames.shape[1], len(frames)),
                       "psnr": errors["psnr"], "kg_error": errors["kg_error"]})
    return points


def psnr_for_kg(frames, kg):
    """The pooled psnr that a KG error of ``kg`` % means on this sequence."""
    spread = np.sum((frames - frames.mean(axis=1, keepdims=True)) ** 2)
    mse = (kg / 100) ** 2 * spread / (frames.shape[0] * frames.shape[1])
    return float(20 * np.log10(bbox_diagonal(frames[0]) / np.sqrt(mse)))


def ours_at(encoder, frames, psnr, mode="inter", **options):
    encoded, report = compress_sequence(encoder, frames, psnr=psnr, mode=mode, **options)
    return {"peer": f"OctaWave {mode}", "psnr_target": psnr, "bytes": report["bytes"], "bpvf": report["bpvf"],
            "bpvf_without_mesh": report["bpvf_without_mesh"], "psnr": report["psnr"], "kg_error": report["kg_error"],
            "image_layers": sum(layer["image_layer"] for layer in report["layers"]),
            "handle_layers": sum(layer["handle_predicted"] for layer in report["layers"]),
            "interpolated_layers": sum(layer["handle_interpolated"] for layer in report["layers"]),
            "handle_percent": 100 * report["handles"] / frames.shape[1], "step_schedule": report["step_schedule"]}


def handle_rows(encoder, frames, name, peer, default):
    """Rows comparing the ``default`` result (the handle-share ladder) with 1 % handles and none,
    at the same psnr target."""
    target = default["psnr_target"]
    one_share = ours_at(encoder, frames, target, handle_fractions=(sequence_handles.HANDLE_FRACTION,))
    linear = ours_at(encoder, frames, target, handle_fractions=(0.0,))
    return [[name, peer, label, p["bpvf"], p["bpvf_without_mesh"], p["psnr"], p["handle_layers"], p["interpolated_layers"]]
            for label, p in ((f"on (chose {default['handle_percent']:.1f} % of 1–8 %)", default), ("on (1 %)", one_share),
                             ("off", linear))]


def plot(curves, path):
    try:
        plt = ensure("matplotlib", "matplotlib.pyplot")
    except Exception:  # noqa: BLE001 - a plot is optional
        return None
    figure, axes = plt.subplots(1, len(curves), figsize=(5 * len(curves), 3.6), squeeze=False)
    for axis, (name, series) in zip(axes[0], curves.items()):
        for label, points in series.items():
            points = sorted(points, key=lambda p: p["bpvf"])
            axis.plot([p["bpvf"] for p in points], [p["psnr"] for p in points], "o-" if "OctaWave" in label else "s--",
                      label=label, ms=3)
        style_axis(axis, name, "bits per vertex per frame", "psnr (dB)")
    return save_figure(figure, path)


SPEED_VERTICES = 10_000  # the speed goals' mesh size


def speed_rows(args):
    """Encode and decode rates of a mesh bent smoothly over 20 layers: the armadillo decimated
    to the goals' 10,000 vertices, and the armadillo itself (14,587), as earlier stops measured."""
    path = os.path.join(args.data, "meshes", "armadillo.obj")
    rows = []
    for label, (V, F) in ((f"armadillo decimated to {SPEED_VERTICES:,}", decimated(path, SPEED_VERTICES)),
                          ("armadillo", load(path))):
        rows += _bend_speed(label, V, F)
    return rows


def _bend_speed(label, V, F):
    S, _ = parameterize(V, F)
    centre, d = V.mean(axis=0), bbox_diagonal(V)
    frames = []
    for k in range(20):
        angle = 0.4 * k / 19 * (V[:, 1] - centre[1]) / d
        x = centre[0] + np.cos(angle) * (V[:, 0] - centre[0]) - np.sin(angle) * (V[:, 2] - centre[2])
        z = centre[2] + np.sin(angle) * (V[:, 0] - centre[0]) + np.cos(angle) * (V[:, 2] - centre[2])
        frames.append(np.column_stack([x, V[:, 1], z]))
    frames = np.stack(frames)
    encoder = sequence_encoder(V, F, S, len(V), size=257)
    step = sequence_codec.step_for_psnr(d, 60.0)
    rows = []
    for handles, fraction in (("on (1 %)", sequence_handles.HANDLE_FRACTION), ("off", 0.0)):
        encode = decode = 0.0
        for _ in range(3):  # best of 3: the machine is shared
            started = time.perf_counter()
            encoded = encoder.encode(frames, step, handle_fraction=fraction)
            encode = max(encode, len(frames) / (time.perf_counter() - started))
            started = time.perf_counter()
            sequence_codec.decode_sequence(encoded.data)
            decode = max(decode, len(frames) / (time.perf_counter() - started))
        handle_layers = sum(layer.handle_predicted for layer in encoded.layers)
        interpolated = sum(layer.interpolated for layer in encoded.layers)
        rows.append([label, len(V), handles, handle_layers, interpolated, len(encoded.data), encode, "≥ 20", decode,
                     "≥ 100", "yes" if encode >= 20 and decode >= 100 else "no"])
    return rows


def run(args):
    tables, curves, summary, handles = [], {}, [], []
    for name in SEQUENCES:
        frames, F = sequence_frames(os.path.join(args.data, "sequences", name))
        if args.quick:
            frames = frames[:6]
        started = time.perf_counter()
        S, _ = parameterize(frames[0], F)
        seconds = time.perf_counter() - started
        encoder = sequence_encoder(frames[0], F, S, frames.shape[1])
        draco = draco_points(frames, F)
        pca = pca_points(frames, F)
        ours = [ours_at(encoder, frames, psnr) for psnr in OUR_PSNR]
        intra = [ours_at(encoder, frames, psnr, "intra") for psnr in OUR_PSNR[1::2]]
        packed = gltfpack_point(frames, F, args.out)
        curves[name] = {"OctaWave inter": ours, "OctaWave intra": intra, "Draco per frame": draco, "PCA": pca}
        rows = [[p["peer"], p.get("psnr_target", "—"), p["bytes"], p["bpvf"], p.get("bpvf_without_mesh", "—"),
                 p["psnr"], p["kg_error"]] for p in ours + intra + draco + pca + ([packed] if packed else [])]
        tables.append({"title": f"{name}: {len(frames)} layers × {frames.shape[1]} vertices, {encoder.size}² image, "
                                f"parameterization {seconds:.2f} s (every byte counted; PCA excludes connectivity)",
                       "columns": ["coder", "psnr target", "bytes", "bpvf", "bpvf w/o mesh chunk", "psnr", "KG %"],
                       "rows": rows})
        for bits, share in ((8, 0.25), (10, 0.5)):
            peer = next(p for p in draco if p["bits"] == bits)
            mine = ours_at(encoder, frames, peer["psnr"])
            summary.append([name, peer["peer"], peer["psnr"], peer["bpvf"], mine["bpvf"], mine["bpvf"] / peer["bpvf"],
                            f"≤ {share:g}", "yes" if mine["bpvf"] <= share * peer["bpvf"] else "no"])
            if bits == 8:
                handles += handle_rows(encoder, frames, name, peer["peer"], mine)
        for peer in pca:
            if peer["components"] == 12:
                mine = ours_at(encoder, frames, psnr_for_kg(frames, peer["kg_error"]))
                summary.append([name, f"{peer['peer']} (KG {peer['kg_error']:.3f} %)", mine["psnr"], peer["bpvf"],
                                mine["bpvf_without_mesh"], mine["bpvf_without_mesh"] / peer["bpvf"], "< 1 (both w/o mesh)",
                                "yes" if mine["bpvf_without_mesh"] < peer["bpvf"] else "no"])
        if packed:
            mine = ours_at(encoder, frames, packed["psnr"])
            summary.append([name, packed["peer"], packed["psnr"], packed["bpvf"], mine["bpvf"],
                            mine["bpvf"] / packed["bpvf"], "≤ 1/3", "yes" if mine["bpvf"] <= packed["bpvf"] / 3 else "no"])
            handles += handle_rows(encoder, frames, name, packed["peer"], mine)
    tables.append({"title": "Targets: our bpvf at the peer's psnr (rate control on psnr)",
                   "columns": ["sequence", "peer", "psnr (dB)", "peer bpvf", "our bpvf", "ratio", "goal", "met"],
                   "rows": summary})
    tables.append({"title": "Handle prediction: the default handle shares, 1 % only, and off (rate control at a peer's psnr)",
                   "columns": ["sequence", "at the psnr of", "handle prediction", "bpvf", "bpvf w/o mesh chunk",
                               "psnr (dB)", "handle-predicted layers", "of which interpolated"], "rows": handles})
    path = plot(curves, os.path.join(args.plots, "sequence_rd.png"))
    if path:
        print(f"plot: {path}")
    tables.append({"title": "Speed after the one-time parameterization (257², bent over 20 layers, 60 dB step, best of 3; "
                            "the goals are stated for 10k vertices)",
                   "columns": ["mesh", "vertices", "handle prediction", "handle-predicted layers", "of which interpolated", "bytes",
                               "encode layers/s", "goal", "decode layers/s", "goal", "met"],
                   "rows": speed_rows(args)})
    return tables
