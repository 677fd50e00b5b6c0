"""Model-coded layers of a sequence stream (``MODL`` chunks): a layer made by handle editing is
stored as what made it — the handles, their targets, the region and the editing settings — and
the decoder regenerates it from an earlier geometry-coded layer (the seed method's "eliminate
the passing object"). Encoder and decoder run the same deterministic code on the same decoded
rest layer and the same decoded faces.
"""

import struct
from dataclasses import dataclass

import numpy as np

from . import varint
from .owv_stream import OwvError, Reader


# What a decoder runs for models is bounded (a 300-byte stream could otherwise ask for hours of
# solves): the deform operator's own limits on units and rotation iterations, a few distinct
# deformations per stream, and MAX_MODEL_WORK vertex solves in all, a deformation with a network
# costing two layers' worth to set up (its network and identity starts are both solved). A solve
# costs about 1 ms + 3.5–7 µs per vertex (2-core machine; ellipsoid, fandisk), so each counts
# as at least MIN_SOLVE_VERTICES vertices — otherwise a tiny mesh could ask for a hundred thousand solves of
# pure overhead. The limit is then one to two minutes of solves at worst; the default deformation
# (5 layers, 10 iterations) fits up to 218k vertices. Encoders code the rest as geometry.
MAX_UNITS = 100
MAX_ROTATION_ITERATIONS = 100
MAX_DEFORMATIONS = 16
MAX_MODEL_WORK = 1 << 24
MIN_SOLVE_VERTICES = 1024


@dataclass
class DeformModel:
    reference: int  # the geometry-coded layer that is the rest shape
    t: float  # where between rest (0) and targets (1) this layer is
    handles: np.ndarray  # (h,) int
    targets: np.ndarray  # (h, 3) handle positions at t = 1
    roi: np.ndarray = None  # (r,) int, or None to grow the region from the handles
    roi_radius: float = 0.25
    units: int = 15
    rotation_iterations: int = 10

    def key(self):
        """What identifies the deformation (every layer of it shares one factorized editor)."""
        roi = b"" if self.roi is None else np.asarray(self.roi, dtype=np.int64).tobytes()
        return (self.reference, np.asarray(self.handles, dtype=np.int64).tobytes(),
                np.asarray(self.targets, dtype=np.float32).tobytes(), roi, float(np.float32(self.roi_radius)),
                self.units, self.rotation_iterations)


def solve_cost(n):
    """What one solve on ``n`` vertices counts for in the budget, in vertex solves."""
    return max(n, MIN_SOLVE_VERTICES)


def work(n, models):
    """Vertex solves a decoder runs to regenerate ``models`` (an iterable of DeformModel) on ``n`` vertices."""
    models = list(models)
    solves = sum(m.rotation_iterations + 1 for m in models)
    setups = {m.key(): m.rotation_iterations + 1 for m in models if m.units}
    return solve_cost(n) * (solves + 2 * sum(setups.values()))


def budget_problem(n, models, other_solves=0):
    """Why a decoder would refuse to regenerate ``models`` on ``n`` vertices, or None.

    ``other_solves``: vertex solves the stream asks for besides (handle-predicted layers)."""
    models = list(models)
    for m in models:
        if not (0 <= m.units <= MAX_UNITS and 0 <= m.rotation_iterations <= MAX_ROTATION_ITERATIONS):
            return (f"a model layer has {m.units} units and {m.rotation_iterations} rotation iterations "
                    f"(at most {MAX_UNITS} and {MAX_ROTATION_ITERATIONS})")
    deformations = len({m.key() for m in models})
    if deformations > MAX_DEFORMATIONS:
        return f"{deformations} deformations are model-coded; a stream holds at most {MAX_DEFORMATIONS}"
    cost = work(n, models) + other_solves
    if cost > MAX_MODEL_WORK:
        return (f"regenerating the model and handle-predicted layers takes {cost:,} vertex solves; a stream allows "
                f"{MAX_MODEL_WORK:,} (fewer layers, vertices or rotation iterations)")
    return None


def pack_indices(values):
    """Vertex indices (k,) → ``u32 count, u32 length`` and LZMA2 of zigzag varints of their differences."""
    deltas = np.diff(np.asarray(values, dtype=np.int64), prepend=0)
    blob = varint.pack(varint.encode(varint.zigzag(deltas)))
    return struct.pack("<II", len(values), len(blob)) + blob


def read_indices(r, n):
    """Indices written by :func:`pack_indices`, each checked to be a distinct vertex of ``n``."""
    count, length = r.unpack("<II")
    if count > n:
        raise OwvError(f"{r.what} chunk lists {count} vertices, the mesh has {n}")
    try:
        values = np.cumsum(varint.unzigzag(varint.decode(varint.unpack(r.take(length), varint.MAX_BYTES * count), count)))
    except ValueError as error:
        raise OwvError(f"{r.what} chunk: {error}") from None
    if count and (values.min() < 0 or values.max() >= n or len(np.unique(values)) != count):
        raise OwvError(f"{r.what} chunk lists vertex indices out of range or twice")
    return values


_ROI, _SHARED = 1, 2  # flags: the model lists its region; the model is an earlier layer's


def payload(k, model, shared_with=None):
    """Bytes of the ``MODL`` chunk of layer ``k``; ``shared_with``: an earlier model-coded layer
    of the same deformation, whose handles, targets and settings this layer reuses."""
    if shared_with is not None:
        return struct.pack("<IIfBI", k, model.reference, model.t, _SHARED, shared_with)
    roi = model.roi is not None
    return (struct.pack("<IIfBfBB", k, model.reference, model.t, _ROI if roi else 0, model.roi_radius, model.units,
                        model.rotation_iterations)
            + pack_indices(model.handles) + np.asarray(model.targets, dtype="<f4").tobytes()
            + (pack_indices(model.roi) if roi else b""))


def read(data, k, n, earlier):
    """The DeformModel of layer ``k`` from its payload, every field checked (``n`` vertices;
    ``earlier``: {layer: DeformModel} of the model-coded layers decoded so far)."""
    r = Reader(data, f"model layer {k}")
    index, reference, t, flags = r.unpack("<IIfB")
    if index != k or reference >= k:
        raise OwvError(f"model layer chunk {k} says it is layer {index} built on layer {reference}")
    if not (np.isfinite(t) and 0 <= t <= 1) or flags > _SHARED or flags == _ROI | _SHARED:
        raise OwvError(f"model layer {k} has t = {t} and flags {flags}")
    if flags == _SHARED:
        (shared_with,) = r.unpack("<I")
        if shared_with not in earlier or earlier[shared_with].reference != reference or r.offset != len(data):
            raise OwvError(f"model layer {k} refers to layer {shared_with}, which is no model of the same rest")
        base = earlier[shared_with]
        return DeformModel(int(reference), float(t), base.handles, base.targets, base.roi, base.roi_radius,
                           base.units, base.rotation_iterations)
    roi_radius, units, iterations = r.unpack("<fBB")
    if not (np.isfinite(roi_radius) and 0 < roi_radius <= 1):
        raise OwvError(f"model layer {k} has region radius {roi_radius}")
    handles = read_indices(r, n)
    if len(handles) == 0:
        raise OwvError(f"model layer {k} has no handles")
    targets = np.frombuffer(r.take(12 * len(handles)), dtype="<f4").reshape(-1, 3).astype(np.float64)
    if not np.isfinite(targets).all():
        raise OwvError(f"model layer {k} has non-finite handle targets")
    roi = read_indices(r, n) if flags & _ROI else None
    if r.offset != len(data):
        raise OwvError(f"model layer {k} has {len(data) - r.offset} trailing bytes")
    return DeformModel(int(reference), float(t), handles, targets, roi, float(roi_radius), int(units), int(iterations))


def regenerate(model, rest, faces, cache):
    """The layer (n, 3) a model describes, from the decoded ``rest`` layer; ``cache`` (a dict)
    keeps one deformer per deformation so its layers share the setup."""
    from .deform import HandleDeformer

    key = model.key()
    if key not in cache:
        cache[key] = HandleDeformer(rest, faces, model.handles, np.asarray(model.targets, dtype=np.float32),
                                    roi=model.roi, roi_radius=float(np.float32(model.roi_radius)),
                                    units=model.units, rotation_iterations=model.rotation_iterations)
    return cache[key].layer(float(np.float32(model.t)))[0]
