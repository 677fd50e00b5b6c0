"""Hostile streams: ten thousand mutated .owv streams; crashes, hangs and memory blow-ups."""

import struct
import time
import tracemalloc
import zlib

import numpy as np

from addon.core import compress, owv_stream
from addon.core.geometry_image import bake_geometry_image
from addon.core.laplacian_editing import LaplacianEditor
from addon.core.model_layers import DeformModel
from addon.core.octahedral import sphere_to_square
from addon.core.owv_stream import OwvError, Reader
from addon.core.sequence import sequence_encoder
from addon.core.sequence_codec import _HANDLES, _IMAGE, _INTRA, _POSITIONS, _SCALED, decode_sequence

from .shapes import icosahedron, icosphere

NAME = "fuzz"
DESCRIPTION = ("decoder robustness: mutated mesh and sequence streams (truncation, bit flips, resealed edits, "
               "chunk swaps, random headers)")


def _ellipsoid():
    V, F = icosahedron()
    S = V / np.linalg.norm(V, axis=1, keepdims=True)
    return S * np.array([2.0, 1.0, 0.5]), F, S


def ellipsoid_stream():
    V, F, S = _ellipsoid()
    image = bake_geometry_image(V, F, S, 65).positions
    return compress.encode(V, image, 65, keep=(5, 20, 100), mesh=(F, sphere_to_square(S))).data


def sequence_stream():
    """Six layers of a squashing ellipsoid, intra every third layer, layers 1 and 2 model-coded
    (the second sharing the first's deformation), so every kind of layer chunk occurs."""
    V, F, S = _ellipsoid()
    frames = np.stack([V * np.array([1 + 0.1 * k, 1.0, 1 - 0.05 * k]) + [0.0, 0.02 * k * k, 0.0] for k in range(6)])
    handles = np.array([0, 3, 5])
    models = {k: DeformModel(0, k / 2, handles, V[handles] + [0.1, 0.0, 0.0], None, 1.0, 0, 2) for k in (1, 2)}
    return sequence_encoder(V, F, S, len(V), size=33).encode(frames, 1e-3, key_interval=3, models=models).data


def bending_stream():
    """Five layers of a 642-vertex sphere whose top cap turns back and forth (a variational
    edit): its inter layers are handle-predicted (the stream has an ``HNDL`` chunk)."""
    S, F = icosphere(3)  # a unit sphere of 642 vertices
    top, bottom = np.argsort(S[:, 2])[-20:], np.argsort(S[:, 2])[:20]
    editor = LaplacianEditor(S, F, np.concatenate([top, bottom]))
    frames = [S]
    for angle in (0.8, -0.5, 1.1, -0.9):
        c, s = np.cos(angle), np.sin(angle)
        turned = (S[top] - [0, 0, 0.5]) @ np.array([[1, 0, 0], [0, c, -s], [0, s, c]]).T + [0, 0, 0.5]
        frames.append(editor.solve(np.concatenate([turned, S[bottom]]), iterations=5))
    return sequence_encoder(S, F, S, len(S), size=33).encode(np.stack(frames), 1e-3).data


def _twisted_sphere(layers, twist, stretch, squash):
    """The 642-vertex unit sphere ``(S, F)`` and ``layers`` frames (T, n, 3), layer ``k``
    twisted about z by ``twist·k·z``, its x stretched by ``1 + stretch·k`` and z squashed by
    ``1 − squash·k``."""
    S, F = icosphere(3)
    frames = []
    for k in range(layers):
        angle = twist * k * S[:, 2]
        x, y = np.cos(angle) * S[:, 0] - np.sin(angle) * S[:, 1], np.sin(angle) * S[:, 0] + np.cos(angle) * S[:, 1]
        frames.append(np.column_stack([x * (1 + stretch * k), y, S[:, 2] * (1 - squash * k)]))
    return S, F, np.stack(frames)


def triples_stream():
    """Four layers of the 642-vertex sphere squashed and twisted a little more each time, at a
    step whose residuals are mostly −1, 0, 1: its layers hold Huffman-coded triples."""
    S, F, frames = _twisted_sphere(4, 0.2, 0.07, 0.05)
    return sequence_encoder(S, F, S, len(S), size=33).encode(frames, 1e-2, handle_fraction=0.0).data


def runs_stream():
    """Four layers of the 642-vertex sphere twisted a quarter as fast as :func:`triples_stream`'s,
    at its step: most vertices of layers 2 and 3 have no residual, so they send blocks of runs."""
    S, F, frames = _twisted_sphere(4, 0.05, 0.0175, 0.0125)
    return sequence_encoder(S, F, S, len(S), size=33).encode(frames, 1e-2, handle_fraction=0.0).data


def scaled_stream():
    """:func:`runs_stream`'s layers at the step schedule (16, 10, 6): every layer sends its
    step in eighths of the header's (flag 128)."""
    S, F, frames = _twisted_sphere(4, 0.05, 0.0175, 0.0125)
    return sequence_encoder(S, F, S, len(S), size=33).encode(frames, 1e-2, handle_fraction=0.0,
                                                             schedule=(16, 10, 6)).data


def learned_stream():
    """Eight layers of the 642-vertex sphere twisted twice as fast as :func:`runs_stream`'s, at
    its step: layers 5 and 7 send their runs of zero triples in codes learned from the layers
    before them (integer block kind 0x22); layer 5 sends them against its neighbours' (flag 32),
    in the codes of such blocks (format version 19)."""
    S, F, frames = _twisted_sphere(8, 0.1, 0.035, 0.025)
    return sequence_encoder(S, F, S, len(S), size=33).encode(frames, 1e-2, handle_fraction=0.0).data


def jiggle(V, layers=6, seed=1, noise=0.01):
    """Layers (layers, n, 3) of a sphere ``V`` (n, 3) whose vertices jiggle at random, most near
    its north pole: residuals no prediction removes, larger where they were larger before."""
    rng = np.random.default_rng(seed)
    amplitude = noise * np.exp(4 * (V[:, 2] - 1))
    return np.stack([V] + [V + amplitude[:, None] * rng.normal(size=V.shape) for _ in range(layers - 1)])


def activity_stream():
    """Six layers of the 642-vertex sphere jiggling (:func:`jiggle`) at a fine step: layers 2–5
    send their vertex ints in Rice codes by their vertices' activity in the layers before
    (integer block kind 0x23, format version 20)."""
    S, F = icosphere(3)
    return sequence_encoder(S, F, S, len(S), size=33).encode(jiggle(S), 3e-4, handle_fraction=0.0).data


def positions_stream():
    """Four layers of the 642-vertex sphere, its vertices in a random order and growing a little
    each time: its MESH chunk sends the walk order as a Lehmer number (order kind 3) and its
    intra layer parallelogram-predicted positions (flag 32)."""
    S, F = icosphere(3)  # a unit sphere of 642 vertices
    shuffled = np.random.default_rng(7).permutation(len(S))
    S, F = S[shuffled], np.argsort(shuffled)[F]
    frames = np.stack([S * (1 + 0.02 * k) for k in range(4)])
    return sequence_encoder(S, F, S, len(S), size=33).encode(frames, 1e-3, handle_fraction=0.0).data


def interpolated_stream():
    """Five layers of the 642-vertex sphere squashed and twisted a little more each time, with
    10 % handles: layer 2 interpolates its handle offsets (flag 64), layer 1 is edited, and
    layers 1, 2 and 4 send their vertex ints against their neighbours' (flag 32)."""
    S, F, frames = _twisted_sphere(5, 0.15, 0.05, 0.04)
    return sequence_encoder(S, F, S, len(S), size=33).encode(frames, 3e-4, handle_fraction=0.1).data


def network_stream():
    """Four layers of the 642-vertex sphere, layers 1–3 model-coded as one handle edit that
    bends its caps sideways: the first ``MODL`` chunk carries a trained wavelet network."""
    S, F = icosphere(3)  # a unit sphere of 642 vertices
    handles = np.concatenate([np.argsort(S[:, 2])[-15:], np.argsort(S[:, 2])[:15]])
    targets = S[handles] + 0.3 * S[handles, 2:] ** 2 * [1.0, 0.0, 0.0]
    models = {k: DeformModel(0, k / 3, handles, targets, None, 1.0, 5, 3) for k in (1, 2, 3)}
    return sequence_encoder(S, F, S, len(S), size=33).encode(np.stack([S] * 4), 1e-4, models=models).data


def layer_block_kinds(data):
    """``(flags, the kind byte of each of its integer blocks in order)`` of every FRAM chunk of
    a current-version sequence stream, in order; the last block is the vertex ints'."""
    layers = []
    for kind, payload, _ in owv_stream.read_chunks(data):
        if kind != "FRAM":
            continue
        r = Reader(payload, "FRAM")
        (flags,), _ = r.unpack("<B"), r.varint()
        r.take(1 if flags & _SCALED else 0)
        r.take(1 if flags & _POSITIONS and not flags & _INTRA else 0)  # the neighbours' weight
        kinds = []
        for present, skip in ((not flags & _INTRA, 0), (flags & _HANDLES, 0), (flags & _IMAGE, 4)):
            if present:
                r.take(skip)
                kinds.append(r.block()[0])
        kinds.append(r.take(1)[0])  # the vertex residual's, whose length the chunk's end implies
        layers.append((flags, kinds))
    return layers


def integer_block_kinds(data):
    """The kind byte of every integer block of a current-version sequence stream's FRAM chunks, in order."""
    return [kind for _, kinds in layer_block_kinds(data) for kind in kinds]


def reseal(blob):
    """``blob`` with every complete chunk's CRC recomputed, so an edit reaches the field checks."""
    out, offset = bytearray(blob[:6]), 6
    while offset + 12 <= len(blob):
        (length,) = struct.unpack_from("<I", blob, offset + 4)
        end = offset + 8 + length
        if end + 4 > len(blob):
            break
        body = blob[offset:end]
        out += body + struct.pack("<I", zlib.crc32(body[:4] + body[8:]))
        offset = end + 4
    return bytes(out + blob[offset:])


def mutations(data, rng, count, header="HEAD"):
    """Yield ``(kind, mutated stream)``."""
    chunks = owv_stream.read_chunks(data)
    for _ in range(count):
        kind = int(rng.integers(5))
        blob = bytearray(data)
        if kind == 0:
            yield "truncation", bytes(blob[:rng.integers(len(blob))])
        elif kind == 1:
            for _ in range(rng.integers(1, 8)):
                blob[rng.integers(len(blob))] ^= 1 << int(rng.integers(8))
            yield "bit flips", bytes(blob)
        elif kind == 2:
            for _ in range(rng.integers(1, 4)):
                blob[rng.integers(6, len(blob))] = int(rng.integers(256))
            yield "resealed edits", reseal(bytes(blob))
        elif kind == 3:
            order = rng.permutation(len(chunks))
            yield "chunk swaps", owv_stream.header_bytes() + b"".join(
                owv_stream.chunk(chunks[i][0], chunks[i][1]) for i in order)
        else:
            payload = rng.integers(0, 256, size=int(rng.integers(0, 96)), dtype=np.uint8).tobytes()
            rest = b"".join(owv_stream.chunk(kind, body) for kind, body, _ in chunks[1:])
            yield "random header", owv_stream.header_bytes() + owv_stream.chunk(header, payload) + rest


def _finite(decoded):
    """Whether every float array of a decode result (positions, frames, vertex positions) is finite."""
    arrays = [a for a in vars(decoded).values() if isinstance(a, np.ndarray) and a.dtype.kind == "f"]
    return all(np.isfinite(a).all() for a in arrays)


def run(args):
    total = 1000 if args.quick else 10_000
    tables = []
    seeds = (("mesh", ellipsoid_stream(), compress.decode, "HEAD", total),
             ("sequence", sequence_stream(), decode_sequence, "SEQH", total),
             ("handle-predicted sequence", bending_stream(), decode_sequence, "SEQH", total // 5),  # Laplacian solves
             ("Huffman-coded sequence", triples_stream(), decode_sequence, "SEQH", total // 2),
             ("run-coded sequence", runs_stream(), decode_sequence, "SEQH", total // 2),
             ("scaled-step sequence", scaled_stream(), decode_sequence, "SEQH", total // 5),
             ("learned-code sequence", learned_stream(), decode_sequence, "SEQH", total // 5),
             ("activity-coded sequence", activity_stream(), decode_sequence, "SEQH", total // 5),
             ("predicted-position sequence", positions_stream(), decode_sequence, "SEQH", total // 2),
             ("interpolated-handle sequence", interpolated_stream(), decode_sequence, "SEQH", total // 5),
             ("wavelet-network sequence", network_stream(), decode_sequence, "SEQH", total // 10))
    for name, data, decode, header, count in seeds:
        rng = np.random.default_rng(12_345)
        stats = {}
        tracemalloc.start()
        for kind, blob in mutations(data, rng, count, header):
            row = stats.setdefault(kind, {"cases": 0, "decoded": 0, "refused": 0, "crashes": 0, "slowest": 0.0})
            row["cases"] += 1
            started = time.perf_counter()
            try:
                decoded = decode(blob)
                if not _finite(decoded):
                    raise ArithmeticError("a decoded layer has non-finite positions")
                row["decoded"] += 1
            except OwvError:
                row["refused"] += 1
            except Exception as error:  # noqa: BLE001 — counting exactly these is the point
                row["crashes"] += 1
                print(f"  crash ({name}, {kind}): {type(error).__name__}: {error}")
            row["slowest"] = max(row["slowest"], time.perf_counter() - started)
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        rows = [[kind, r["cases"], r["decoded"], r["refused"], r["crashes"], r["slowest"]]
                for kind, r in sorted(stats.items())]
        tables.append({"title": f"{count} mutated {name} streams of {len(data)} bytes (peak traced memory "
                                f"{peak / 2 ** 20:.1f} MiB; goal: 0 crashes — errors other than a refusal, or "
                                "non-finite decoded positions — no decode over 2 s, under 1 GiB)",
                       "columns": ["mutation", "cases", "decoded", "refused", "crashes", "slowest decode (s)"],
                       "rows": rows})
    return tables
