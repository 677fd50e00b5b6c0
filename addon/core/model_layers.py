"""Model-coded layers of a sequence stream (``MODL`` chunks): a layer made by handle editing is
stored as what made it — the handles, their targets, the region, the editing settings and,
from format version 9, the trained wavelet network and which start the rotations take — and
the decoder regenerates it from an earlier geometry-coded layer (the seed method's "eliminate
the passing object"). Encoder and decoder run the same Laplacian editing on the same decoded
rest layer and faces. Version 8 streams carry no network: their decoder trains it again, which
agrees with the encoder only where both run the same numerics.
"""

import struct
from dataclasses import dataclass, replace

import numpy as np

from . import varint
from .mother_wavelets import FAMILIES
from .owv_stream import VERSION, OwvError, Reader
from .threads import one_blas_thread
from .wavelet_network import MAX_DILATION, MIN_DILATION, WaveletNetwork


# What a decoder runs for models is bounded (a 300-byte stream could otherwise ask for hours of
# solves): the deform operator's own limits on units and rotation iterations, a few distinct
# deformations per stream, and MAX_MODEL_WORK vertex solves in all, a deformation whose start is
# still to be chosen (by the encoder, or the decoder of a version 8 stream) costing two layers'
# worth more (its network and identity starts are both solved). A solve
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
    start: str = None  # "network" or "identity" once trained (see trained); None: chosen when regenerated
    network: WaveletNetwork = None  # the trained network, float32 values, for a "network" start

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
    setups = {m.key(): m.rotation_iterations + 1 for m in models if m.units and m.start is None}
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
_STARTS = ("identity", "network")
_NETWORK_VERSION = 9  # the first format version whose MODL chunks carry the network and start


def payload(k, model, shared_with=None, version=VERSION):
    """Bytes of the ``MODL`` chunk of layer ``k``; ``shared_with``: an earlier model-coded layer
    of the same deformation, whose handles, targets, settings and network this layer reuses."""
    if shared_with is not None:
        return struct.pack("<IIfBI", k, model.reference, model.t, _SHARED, shared_with)
    roi = model.roi is not None
    data = (struct.pack("<IIfBfBB", k, model.reference, model.t, _ROI if roi else 0, model.roi_radius, model.units,
                        model.rotation_iterations)
            + pack_indices(model.handles) + np.asarray(model.targets, dtype="<f4").tobytes()
            + (pack_indices(model.roi) if roi else b""))
    if version < _NETWORK_VERSION or not model.units:
        return data
    if model.start is None:
        raise ValueError(f"model layer {k} has no network yet: train it first (model_layers.trained)")
    data += struct.pack("<B", _STARTS.index(model.start))
    return data + (_pack_network(model.network) if model.start == "network" else b"")


def _pack_network(network):
    """``u8 u``, ``u`` family bytes, then f32 box corner (3), box extent, T (u, 3), D (u,),
    W (u, 3), A (3, 3) and b (3,)."""
    D = np.clip(np.asarray(network.D, dtype=np.float32), np.float32(MIN_DILATION), np.float32(MAX_DILATION))
    values = np.concatenate([network.lo, [network.scale], network.T.ravel(), D, network.W.ravel(),
                             network.A.ravel(), network.b])
    return (struct.pack("<B", len(network.families)) + bytes(FAMILIES.index(f) for f in network.families)
            + values.astype("<f4").tobytes())


def _read_network(r, k, units):
    """The network :func:`_pack_network` wrote (float32 values as float64), every field checked."""
    (u,) = r.unpack("<B")
    if u > units:
        raise OwvError(f"model layer {k}'s network has {u} units, its settings {units}")
    families = list(r.take(u))
    if any(f >= len(FAMILIES) for f in families):
        raise OwvError(f"model layer {k}'s network names an unknown wavelet family")
    values = np.frombuffer(r.take(4 * (16 + 7 * u)), dtype="<f4")
    D = values[4 + 3 * u:4 + 4 * u]
    if (not np.isfinite(values).all() or not values[3] > 0
            or not ((D >= np.float32(MIN_DILATION)) & (D <= np.float32(MAX_DILATION))).all()):
        raise OwvError(f"model layer {k}'s network has non-finite values, a box extent {values[3]} "
                       f"or dilations outside {MIN_DILATION} … {MAX_DILATION}")
    lo, scale, T, D, W, A, b = np.split(values.astype(np.float64), np.cumsum([3, 1, 3 * u, u, 3 * u, 9]))
    return WaveletNetwork([FAMILIES[f] for f in families], T.reshape(u, 3), D, W.reshape(u, 3), A.reshape(3, 3), b,
                          lo, float(scale[0]))


def read(data, k, n, earlier, version=VERSION):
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
        return replace(earlier[shared_with], reference=int(reference), t=float(t))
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
    start, network = None, None
    if version >= _NETWORK_VERSION:
        start = "identity"
        if units:
            (choice,) = r.unpack("<B")
            if choice >= len(_STARTS):
                raise OwvError(f"model layer {k} names rotation start {choice} (0 identity, 1 network)")
            start = _STARTS[choice]
            network = _read_network(r, k, units) if start == "network" else None
    if r.offset != len(data):
        raise OwvError(f"model layer {k} has {len(data) - r.offset} trailing bytes")
    return DeformModel(int(reference), float(t), handles, targets, roi, float(roi_radius), int(units), int(iterations),
                       start, network)


@one_blas_thread
def trained(model, rest, faces):
    """``model`` with the network and start its stream stores: trained and chosen on the rest
    layer (n, 3) it deforms, as the deform operator did (the same inputs, so the same network
    and start), the network then rounded to the stream's float32."""
    from .deform import HandleDeformer

    if not model.units:
        return replace(model, start="identity")
    chooser = HandleDeformer(rest, faces, model.handles, model.targets, roi=model.roi, roi_radius=model.roi_radius,
                             units=model.units, rotation_iterations=model.rotation_iterations)
    network = _read_network(Reader(_pack_network(chooser.network), "trained network"), -1, model.units)
    return replace(model, start=chooser.start, network=network if chooser.start == "network" else None)


@one_blas_thread
def regenerate(model, rest, faces, cache):
    """The layer (n, 3) a model describes, from the decoded ``rest`` layer; ``cache`` (a dict)
    keeps one deformer per deformation so its layers share the setup. A model without a start
    (a version 8 stream's) trains its network and chooses its start here."""
    from .deform import HandleDeformer

    key = model.key()
    if key not in cache:
        cache[key] = HandleDeformer(rest, faces, model.handles, np.asarray(model.targets, dtype=np.float32),
                                    roi=model.roi, roi_radius=float(np.float32(model.roi_radius)),
                                    units=model.units, rotation_iterations=model.rotation_iterations,
                                    network=model.network, start=model.start)
    return cache[key].layer(float(np.float32(model.t)))[0]
