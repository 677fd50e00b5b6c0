"""Multi-layer coding of a deformation sequence with constant connectivity (DESIGN §Pipeline 6).

Every layer ``V_k`` (n, 3) is coded in closed loop against what the decoder already has:

1. **Prediction.** An intra layer is predicted by the header's box centre. An inter layer is
   predicted, channel by channel, from the decoded layers of its group (the group's intra
   layer and up to ``references`` most recent ones) plus an affine map of the previous one:
   ``P_c = L_c + Σ_j α_j (D_j,c − L_c) + β·L + γ`` with ``L`` the previous decoded layer.
   The encoder fits α, β, γ by least squares against the true layer and sends them as
   integers in steps the decoder derives from its reference layers (``core/layer_predictor.py``).
   A layer that moves within the span of earlier poses is predicted almost exactly.
   **Smoothed references.** The decoded layers carry their quantizer's noise, which those
   differences would carry into the prediction; the encoder also fits the same predictor on
   the differences smoothed over the mesh (plus the group layer's detail on the smoothed last
   layer, :func:`_differences`) and keeps whichever leaves less error (elastic cow at Draco
   8-bit's psnr: 7.8 → 7.1 bpvf).
   **Handle prediction.** Poses that bend and turn (articulated or variational deformations)
   leave no linear prediction close; for them the encoder may send the true positions of a
   few handles (farthest-point samples of the first layer, listed once in ``HNDL``) as offsets
   from the linear prediction, and the prediction becomes the group's intra layer deformed by
   rotation-aware Laplacian editing onto those handles (``core/laplacian_editing.py``), or the
   linear prediction plus a field interpolating the offsets, whose handles (format version 15)
   go where the motion no affine map explains is (:func:`sequence_handles.handle_sets`).
2. **Geometry-image layer.** The residual is baked through the shared bake matrix ``B``,
   wavelet transformed, dead-zone quantized with step ``ratio · step`` and read back through
   ``R``. The encoder tries each ratio (and no image layer) and keeps the cheapest.
3. **Per-vertex residual layer.** What the image misses is quantized with ``step`` at every
   vertex (dead zone ``DEAD_ZONE · step``, and in sparse layers no triple worth less than
   ``TRIPLE_GAIN`` step², so no coordinate is off by more than ``ERROR_BOUND · step``), so the
   stream reaches any quality the quantizer allows despite the image's resampling floor. An
   inter stream's intra layers use a quarter step: every layer predicted from them inherits
   their error (cactus at 55 dB: 5.68 → 4.30 bpvf with handle prediction).
   **Step schedules** (format version 16). A layer may scale the header's step by ``e / 8``:
   rate control tries coarser intra layers, and inter layers alternately coarser and finer
   (a time-share between two quantizers), and keeps a schedule where it saves bytes (elastic
   cow at Draco 8-bit's psnr: 32,851 → 31,921 bytes; the cactus keeps the plain one).

An intra layer may instead send its positions rounded to the step (not dead-zoned) as integers,
each predicted from its decoded neighbours (``core/parallelogram.py``, format version 11): no
image part, no per-vertex layer; the encoder keeps whichever is smaller (elastic cow's rest
layer at its quarter step: 8.0 → 5.1 KB).

The decoder needs only the stream: its ``MESH`` chunk carries connectivity and each vertex's
unfolded position, from which ``R`` is rebuilt. The encoder builds ``R`` from the same
quantized positions, so encoder and decoder predict from identical layers.
"""

import hashlib
import struct
from dataclasses import dataclass, replace

import numpy as np

from . import (compress, handle_interpolation, int_blocks, layer_predictor, mesh_chunk, model_layers, owv_stream,
               varint, wavelet_codec)
from .bake import readback_matrix_uv
from .octahedral import check_image_size
from .owv_stream import OwvError, Reader
from .parallelogram import MAX_MAGNITUDE, NeighbourMeans, ParallelogramPredictor, coloured_means
from .sequence_handles import (HANDLE_FRACTION, HANDLE_KINDS, MAX_HANDLES, HandlePredictor, handle_sets,
                               handles_payload, read_handle_set, solve_budget_problem)
from .threads import one_blas_thread
from .topology import vertex_adjacency

MODES = ("intra", "inter")
DEFAULT_REFERENCES = 8
WAVELET_RATIOS = (1.0, 2.0, 4.0, 8.0)  # image-layer step / vertex step tried per layer
DEAD_ZONE = 0.65  # residuals below 0.65 step are dropped: measured 6-11 % fewer bits at equal psnr
# In a layer with under SPARSE_SHARE of its vertices' residual triples nonzero, a triple whose coding
# cuts the squared error by less than TRIPLE_GAIN step² is dropped too (a lone triple costs its symbol
# and a split run of zeros): elastic cow at fixed steps, 1.4 % fewer bytes at Draco 8-bit's psnr, none
# at 10-bit's; cactus within ±0.5 %.
SPARSE_SHARE = 0.5
TRIPLE_GAIN = 0.5
ERROR_BOUND = max(DEAD_ZONE, (1 + TRIPLE_GAIN) / 2)  # steps no vertex residual's coordinate is off by more than
# In a dense layer whose dead-zoned ints average RATE_ROUNDED_MEAN or more, each coordinate is rounded
# down or up by its squared error plus RATE_WEIGHT step² per bit its magnitude costs (:func:`_rounded_by_rate`)
RATE_ROUNDED_MEAN = 1.0  # below, runs and triples make a nonzero int cost more than its magnitude's share
RATE_WEIGHT = 2 * np.log(2) / 12  # step² a bit is worth where a quantizer's error is step²/12 (−dD/dR)
RATE_MAGNITUDES = 32  # the magnitudes whose bits the histogram tells apart; larger ones share the last
MAX_LAYERS = 100_000
MAX_VERTEX_LAYERS = 1 << 25  # vertices × layers: the decoded frames are at most 768 MiB of float64
MAX_REFERENCES = 64
HANDLE_STEP_RATIO = 0.25  # edited handle offsets in quarter steps: their error spreads over the whole layer
INTERPOLATED_STEP_RATIO = 0.5  # interpolated ones in half steps: elastic cow at 53.7 / 65.8 / 79.8 dB 4.0 / 2.5 / 1.5 % fewer bytes
HANDLE_PATIENCE = 3  # a group's layers stop trying a handle prediction after this many trials in a row it lost
HANDLE_GROUP_BYTES_PER_VERTEX = 0.1  # what a group's handle trials must save before it starts (the decoder's factorization)
KEY_STEP_RATIO = 0.25  # an inter stream's intra layers in quarter steps: every later layer inherits their error
# Each layer's step in eighths of the header's: (intra layers, inter layers an even number of layers past
# their group's intra one, an odd number). Rate control tries them in turn while they save bytes.
STEP_SCHEDULES = ((8, 8, 8), (16, 8, 8), (16, 10, 6))
MAX_STEP_EIGHTHS = 64  # a layer's step is at most 8 × the header's
_QUANTIZED_COEFFICIENTS = 10  # the first format version whose predictor coefficients are integers, not f32
SMOOTHING = 4  # neighbour-averaging passes over the predictor's layer differences (0: none, as in version 4)
MAX_SMOOTHING = 64
# layer flags
_INTRA, _IMAGE, _HANDLES, _FINE, _SMOOTHED, _POSITIONS, _INTERPOLATED, _SCALED = 1, 2, 4, 8, 16, 32, 64, 128
_PREDICTED_POSITIONS = 11  # the first format version whose intra layers may send predicted positions
_INTERPOLATED_HANDLES = 12  # the first whose handle layers may interpolate their offsets instead of editing
_HALF_STEP_INTERPOLATION = 13  # the first whose interpolated offsets are in INTERPOLATED_STEP_RATIO steps
_HANDLES_BY_KIND = 15  # the first whose HNDL chunk may list edited and interpolated layers' handles apart
_STEP_SCHEDULES = 16  # the first whose layers may scale the header's step (FRAM flag 128 and a byte of eighths)
_COMPACT_LAYERS = 17  # the first whose FRAM heads are compact, whose layers' last block runs to the chunk's end,
# whose inter layers' vertex residuals may take learned codes and whose HNDL lists are Rice-coded gaps
_NEIGHBOUR_INTS = 18  # the first whose inter layers may send their vertex ints against their neighbours'
# (flag _POSITIONS and a byte of the weight in eighths; parallelogram.NeighbourMeans)
NEIGHBOUR_WEIGHTS = (3, 4, 5, 6, 7)  # the weights, in eighths, whose entropy estimates the encoder compares
_LEARNED_AGAINST = 19  # the first whose blocks sent against the neighbours' ints may be in codes learned from such blocks
_COLOURED_NEIGHBOURS = 19  # the first whose "earlier" neighbours are by colour (parallelogram.coloured_means), not level
_BLOCKS_BY_ACTIVITY = 20  # the first whose inter layers' vertex ints may be in Rice codes by activity (block kind 35)


def _dead_zone(x, zone):
    """Integers for ``x``: 0 while |x| < zone, then rounding toward zero past the zone."""
    return (np.sign(x) * np.floor(np.abs(x) + 1.0 - zone)).astype(np.int64)


def _vertex_ints(x):
    """The vertex residual's ints (n, 3) for ``x`` (n, 3) in steps: dead-zoned coordinates with,
    in a sparse layer, no triple that gains less than ``TRIPLE_GAIN`` step², and in a dense one
    of large ints coordinates rounded by rate (:func:`_rounded_by_rate`). A dropped triple's coordinates are
    each under ``(1 + TRIPLE_GAIN) / 2`` (a coded ±1 gains 2|x| − 1), so none is off by more than
    ``ERROR_BOUND`` steps."""
    q = _dead_zone(x, DEAD_ZONE)
    if np.count_nonzero(q.any(axis=1)) < SPARSE_SHARE * len(q):
        q[np.einsum("ij,ij->i", x, x) - np.einsum("ij,ij->i", x - q, x - q) < TRIPLE_GAIN] = 0
        return q
    return _rounded_by_rate(x, q) if np.abs(q).mean() >= RATE_ROUNDED_MEAN else q


def _rounded_by_rate(x, q):
    """``x`` (n, 3) in steps, each coordinate rounded down or up, whichever costs less: its squared
    error plus ``RATE_WEIGHT`` step² per bit of its magnitude, a magnitude's bits taken from the
    histogram of the dead-zoned ``q`` (n, 3) (plus a sign bit for a nonzero one). The threshold
    between magnitudes j and j + 1 is then 0.5 + RATE_WEIGHT / 2 · (bits of j + 1 − bits of j),
    kept within 0.5 … ``DEAD_ZONE``, so no coordinate is off by more than the dead zone allows.

    The dead zone suits small ints, where a nonzero one costs bits: a layer of large ones pays
    for its bias toward zero in error (27 % more squared error where the residual is even across
    a step) and saves few bits. Rate control at the cow's gltfpack psnr (format 20): 141,655 →
    137,768 bytes, where plain rounding took 137,810. Rounding every dense layer so moved the
    cow at 8-bit Draco's psnr by +0.2 … +0.9 % (30,543 → 30,606 … 30,823), where the histogram
    misprices the runs and triples of small ints; layers of large ints only, 30,550."""
    top = RATE_MAGNITUDES
    counts = np.bincount(np.minimum(np.abs(q), top).ravel(), minlength=top + 1) + 1.0
    bits = -np.log2(counts / counts.sum()) + (np.arange(top + 1) > 0)
    more = np.diff(bits, append=2 * bits[-1] - bits[-2])  # what j + 1 costs over j
    thresholds = np.clip(0.5 + RATE_WEIGHT / 2 * more, 0.5, DEAD_ZONE)
    magnitude = np.abs(x)
    low = np.floor(magnitude)
    up = magnitude - low >= thresholds[np.minimum(low, top).astype(np.int64)]
    return (np.sign(x) * (low + up)).astype(np.int64)


def size_problem(vertices, layers):
    """Why ``layers`` layers of ``vertices`` vertices do not fit one sequence stream, or None."""
    if vertices > compress.MAX_VERTICES:
        return f"a sequence stream holds at most {compress.MAX_VERTICES:,} vertices; this mesh has {vertices:,}"
    if layers > MAX_LAYERS or vertices * layers > MAX_VERTEX_LAYERS:
        return (f"a sequence stream holds at most {MAX_VERTEX_LAYERS:,} vertices × layers; {layers:,} layers of "
                f"{vertices:,} vertices are {vertices * layers:,} (split the sequence)")
    return None


def image_size_for(vertices):
    """The smallest ``2^k + 1`` side whose pixel count reaches 1.4 × the vertex count (≥ 33)."""
    size = 33
    while size * size < 1.4 * vertices and size < 4097:
        size = 2 * size - 1
    return size


def step_for_psnr(diagonal, psnr):
    """Vertex quantizer step whose rounding error alone gives ``psnr``: rms error = step / 2."""
    return 2.0 * diagonal * 10 ** (-psnr / 20.0)


@dataclass
class SequenceHeader:
    vertices: int
    layers: int
    size: int
    wavelet: str
    levels: int
    step: float
    centre: np.ndarray
    mode: str
    key_interval: int  # an intra layer every K layers (0: only the first)
    references: int
    frame_start: int = 1
    fps: float = 24.0
    smoothing: int = 0  # passes of :class:`layer_predictor.Smoother` over the predictor's differences


@dataclass
class LayerInfo:
    index: int
    intra: bool
    image_ratio: float  # 0 when the layer has no geometry-image part
    bytes: int  # bytes of this layer's chunk
    end: int  # stream prefix length through this layer
    model: bool = False  # stored as the handle edit that made it
    handle_predicted: bool = False  # predicted from handle offsets (by Laplacian editing, or interpolated)
    interpolated: bool = False  # the linear prediction plus the offsets' interpolating field


@dataclass
class EncodedSequence:
    data: bytes
    header: SequenceHeader
    layers: list  # LayerInfo per layer
    decoded: np.ndarray  # (T, n, 3) what the decoder will produce
    mesh_bytes: int = 0  # of the MESH chunk (without positions when no layer has an image part)
    handle_bytes: int = 0  # of the HNDL chunk (0: no layer is handle-predicted)
    handle_count: int = 0  # handles listed in it
    dropped_images: bool = False  # smaller coded without the image layers it first chose
    schedule: tuple = STEP_SCHEDULES[0]  # the layers' steps in eighths of the header's


@dataclass
class DecodedSequence:
    header: SequenceHeader
    frames: np.ndarray  # (T, n, 3)
    faces: np.ndarray  # (m, 3)
    uv: np.ndarray  # (n, 2) unfolded vertex positions


def is_sequence_stream(data):
    """Whether a stream's first chunk is a sequence header (the decoders check everything else)."""
    return bytes(data[:4]) == owv_stream.MAGIC and bytes(data[6:10]) == b"SEQH"


# --- prediction ----------------------------------------------------------------------------

def _reference_indices(k, header, model_coded=()):
    """Decoded layers layer ``k`` may be predicted from (its group only, for random access;
    never a model-coded layer, whose regeneration is only as exact as floating point)."""
    group = k - k % header.key_interval if header.key_interval else 0
    recent = [j for j in range(group + 1, k) if j not in model_coded][-header.references:]
    return [group] + recent


# --- encoder -------------------------------------------------------------------------------

class SequenceEncoder:
    """The parameterization-dependent parts, built once and shared by every layer.

    Parameters
    ----------
    F : (m, 3) int            connectivity of every layer
    B : (size², n) sparse     bake matrix restricted to the user's vertices
    uv : (n, 2) float         each vertex's unfolded square position
    size : int                geometry image side
    """

    def __init__(self, F, B, uv, size, wavelet=wavelet_codec.WAVELET, levels=None):
        check_image_size(size)
        self.B = B.tocsr()
        self.lay = wavelet_codec.layout(size, wavelet, levels)
        connectivity, positions = mesh_chunk.encode_mesh_parts(np.asarray(F, dtype=np.int64), uv,
                                                               mesh_chunk.uv_bits_for(size))
        self.mesh_payload = connectivity + positions
        self.bare_mesh_payload = connectivity + mesh_chunk.NO_POSITIONS  # for streams without image layers
        self.faces, quantized_uv = mesh_chunk.decode_mesh(self.mesh_payload, len(uv))  # what the decoder has
        self.R = readback_matrix_uv(quantized_uv, size)
        graph = vertex_adjacency(len(uv), self.faces)
        self.positions = _positions_predictor(len(uv), self.faces, graph)  # None: too many levels to decode
        self.neighbours = _neighbour_means(graph)  # None: a colouring too long to decode
        self.size = size
        self._trained = {}  # (deformation, its rest layer's bytes) → (start, network); rate control re-encodes
        self._handle_frames, self._handle_sets = None, {}  # the last frames' digest, and their handle_sets by share

    def _handles_for(self, frames, fraction):
        """:func:`handle_sets` of ``frames`` at ``fraction``, kept while the same frames are coded
        (rate control's tries: cactus 15-48 ms each, armadillo bend 53 ms; the digest 1-5 ms)."""
        key = hashlib.blake2b(np.ascontiguousarray(frames), digest_size=16).digest()
        if key != self._handle_frames:
            self._handle_frames, self._handle_sets = key, {}
        if fraction not in self._handle_sets:
            self._handle_sets[fraction] = handle_sets(frames, fraction)
        return self._handle_sets[fraction]

    def _trained_model(self, model, rest):
        """``model`` with its network and start (:func:`model_layers.trained`), trained once per rest layer."""
        key = (model.key(), rest.tobytes())
        if key not in self._trained:
            trained = model_layers.trained(model, rest, self.faces)
            self._trained[key] = trained.start, trained.network
        start, network = self._trained[key]
        return replace(model, start=start, network=network)

    @one_blas_thread
    def encode(self, frames, step, image_ratios=WAVELET_RATIOS, **options):
        """Code ``frames`` (T, n, 3) with vertex quantizer ``step``; returns EncodedSequence.

        A stream none of whose layers has an image part sends no unfolded positions (cactus:
        5.1 of the ``MESH`` chunk's 14.4 KB). When the image layers chosen layer by layer save
        less than that (fine steps, where the per-vertex residual carries the layer), the
        sequence is also coded without them and the smaller stream is kept. Coding with image
        layers stops early once they could not pay for the positions even if the layers still
        to come saved twice as much as those so far did (armadillo bend at 60 dB: its image
        layers saved 0.6 KB, its positions cost 11.7 KB).

        Keyword options are those of :meth:`_encode`.
        """
        positions_bits = 8 * (len(self.mesh_payload) - len(self.bare_mesh_payload))
        shared = {}  # both passes share the handle predictions' factorizations and interpolations
        plain_intra = {}  # and the intra layers the first pass gave no image part
        encoded, saved_bits = self._encode(frames, step, image_ratios=image_ratios,
                                           give_up_below=positions_bits if image_ratios else 0, shared=shared,
                                           plain_intra=plain_intra, **options)
        if encoded is None or (any(info.image_ratio for info in encoded.layers) and saved_bits < positions_bits):
            plain, _ = self._encode(frames, step, image_ratios=(), shared=shared, plain_intra=plain_intra,
                                    **options)
            if encoded is None or len(plain.data) < len(encoded.data):
                plain.dropped_images = True
                return plain
        return encoded

    def _encode(self, frames, step, mode="inter", key_interval=0, references=DEFAULT_REFERENCES,
                image_ratios=WAVELET_RATIOS, frame_start=1, fps=24.0, progress=None, models=None,
                handle_fraction=HANDLE_FRACTION, smoothing=SMOOTHING, schedule=STEP_SCHEDULES[0], give_up_below=0,
                shared=None, plain_intra=None):
        """Code ``frames`` (T, n, 3) with vertex quantizer ``step``: ``(EncodedSequence, the bits
        its image layers saved by the entropy estimate)``; ``(None, those bits)`` once, from the
        third layer on, twice their rate so far over every layer stays below ``give_up_below``.
        ``shared``: what passes over the same ``frames`` share: the handle predictor's cache (see
        :class:`sequence_handles.HandlePredictor`). ``plain_intra``:
        {layer: what :meth:`_code_residual` returned} for intra layers coded without an image part,
        which a later pass without image layers takes as they are (the armadillo bend's rest
        layer: 83 of the second pass's 700 ms); this pass adds its own.

        ``smoothing``: neighbour-averaging passes over the differences an inter layer is
        predicted from (0: the raw decoded layers, as format version 4 predicts).

        ``schedule``: each layer's step in eighths of ``step`` (see ``STEP_SCHEDULES``).

        ``handle_fraction``: handles per vertex offered to inter layers that a linear prediction
        misses by more than a quarter step (0: never), which try both handle predictions
        (``HANDLE_KINDS``) and keep the cheapest coding. Edited layers start only once a group's
        editing trials have saved ``HANDLE_GROUP_BYTES_PER_VERTEX`` bytes a vertex (its decoder
        then factorizes the group's editing system: 0.17 s on the armadillo); interpolated ones
        cost a decoder milliseconds. A group stops trying a kind after ``HANDLE_PATIENCE``
        layers in a row where it was not the cheapest (editing an elastic motion, which edits of
        the group's rest layer do not follow: the cow's encode took 3.2× the time without
        handles otherwise).

        ``models``: {layer: model_layers.DeformModel} for layers stored as the handle edit that
        made them (their rows of ``frames`` are only used to measure them). ``progress(fraction,
        message)`` is called after each layer.
        """
        frames = np.asarray(frames, dtype=np.float64)
        plain_intra = {} if plain_intra is None else plain_intra
        if mode not in MODES:
            raise ValueError(f"unknown sequence mode '{mode}' (choose from {', '.join(MODES)})")
        if not (np.isfinite(step) and step > 0):
            raise ValueError(f"the quantizer step must be positive, not {step}")
        if not 1 <= references <= MAX_REFERENCES:
            raise ValueError(f"references must be between 1 and {MAX_REFERENCES}")
        if not 0 <= smoothing <= MAX_SMOOTHING:
            raise ValueError(f"smoothing must be between 0 and {MAX_SMOOTHING} passes")
        if len(schedule) != 3 or not all(1 <= e <= MAX_STEP_EIGHTHS for e in schedule):
            raise ValueError(f"a step schedule is three steps in eighths of the step (1 … {MAX_STEP_EIGHTHS}), "
                             f"not {schedule}")
        too_large = size_problem(frames.shape[1], frames.shape[0])
        if too_large:
            raise ValueError(too_large)
        lo, hi = frames[0].min(axis=0), frames[0].max(axis=0)
        header = SequenceHeader(frames.shape[1], len(frames), self.size, self.lay.wavelet, self.lay.levels,
                                float(step), 0.5 * (lo + hi), mode, int(key_interval) if mode == "inter" else 1,
                                int(references), int(frame_start), float(fps), int(smoothing))
        n = frames.shape[1]
        smoother = (layer_predictor.Smoother(self.faces, n, header.smoothing) if header.smoothing and mode == "inter"
                    else None)
        decoded = np.empty_like(frames)
        infos, models, deformers = [], dict(models or {}), {}
        too_costly = model_layers.budget_problem(n, models.values())
        if too_costly:
            raise ValueError(too_costly)
        shared = {} if shared is None else shared
        handles = None
        if mode == "inter":
            handles = self._handles_for(frames, handle_fraction)
        predictor = HandlePredictor(handles, self.faces, shared) if handles is not None else None
        uneditable, edited = set(), []  # groups whose rest cannot be edited; the group of each edited layer
        interpolated = 0  # layers predicted by interpolated handle offsets
        losing = {}  # (group, kind) → its trials in a row where that handle prediction was not the cheapest
        unpaid = {}  # group → what its trials saved, towards the decoder's factorization
        data = bytearray()  # the layer chunks; the stream's head is known only at the end
        saved_bits = 0.0
        first_with_key = {}  # deformation → its first model-coded layer, which later layers point to
        learned = {}  # the group's LearnedCodes at each step, in eighths, and its Activity (see _learned_codes)
        for k, target in enumerate(frames):
            intra = _is_intra(k, header)
            eighths = schedule[0] if intra else schedule[2 - _group_offset(k, header) % 2]
            step = header.step * eighths / 8  # what the decoder derives from the layer's eighths
            if k in models:
                model = models[k]
                if intra or not 0 <= model.reference < k or model.reference in models:
                    raise ValueError(f"layer {k} cannot be model-coded on layer {model.reference} (it is intra, "
                                     "or its rest layer is not an earlier geometry-coded layer)")
                key = model.key()
                first = first_with_key.get(key)
                if first is None:
                    first_with_key[key] = k
                    model = self._trained_model(model, frames[model.reference])
                payload = model_layers.payload(k, model, first)
                decoded[k] = model_layers.regenerate(model, decoded[model.reference], self.faces, deformers)
                data += owv_stream.chunk("MODL", payload)
                infos.append(LayerInfo(k, False, 0.0, len(payload) + 12, len(data), model=True))
            else:
                smoothed = False
                codes = _learned_codes(learned, intra, eighths)
                if intra:
                    coefficients = np.zeros((3, 0), np.int64)
                    prediction = np.broadcast_to(header.centre, target.shape)
                else:
                    group, *_ = indices = _reference_indices(k, header, models)
                    coefficients, prediction, smoothed = layer_predictor.best_predictor(indices, decoded, smoother,
                                                                                        target, step)
                if intra and k in plain_intra:
                    payload, decoded[k], ratio, saved, ints = plain_intra[k]
                else:
                    payload, decoded[k], ratio, saved, ints = self._code_residual(
                        k, intra, coefficients, prediction, target, step, image_ratios,
                        fine=intra and mode == "inter", smoothed=smoothed, eighths=eighths, learned=codes)
                    if intra and not ratio:  # from its frame alone: a pass without image layers codes it the same
                        plain_intra[k] = payload, decoded[k].copy(), ratio, saved, ints
                if predictor is not None and intra and k + 1 < len(frames) and not _is_intra(k + 1, header):
                    predictor.prepare(k, decoded[k])  # the group's inter layers may try handles
                tries = [] if predictor is None or intra else [
                    kind for kind in HANDLE_KINDS if losing.get((group, kind), 0) < HANDLE_PATIENCE]
                if tries and np.sqrt(np.mean((target - prediction) ** 2)) > 0.25 * step:
                    editable = ("edited" in tries and group not in uneditable
                                and solve_budget_problem(n, models.values(), edited + [group]) is None)
                    interpolable = ("interpolated" in tries and handle_interpolation.size_problem(
                        n, len(handles["interpolated"]), interpolated + 1) is None)
                    trials = self._code_with_handles(k, predictor, decoded[group], group, coefficients, prediction,
                                                     target, step, image_ratios, smoothed, editable, interpolable,
                                                     eighths, codes)
                    if editable and trials["edited"] is None:  # collapsed triangles in the group's rest layer
                        uneditable.add(group)
                    savings = {kind: len(payload) - len(trial[0]) for kind, trial in trials.items() if trial}
                    best = max(savings, key=savings.get) if max(savings.values(), default=0) > 0 else None
                    for kind in tries:  # a kind that is not the best this many times in a row stops
                        losing[group, kind] = 0 if kind == best else losing.get((group, kind), 0) + 1
                    # a group's edited layers start once its trials have saved what the decoder's
                    # factorization for them is worth; interpolated ones cost it no factorization
                    if savings.get("edited", 0) > 0:
                        unpaid[group] = unpaid.get(group, 0) + savings["edited"]
                    if best == "edited" and not (group in edited or unpaid[group] > HANDLE_GROUP_BYTES_PER_VERTEX * n):
                        best = "interpolated" if savings.get("interpolated", 0) > 0 else None
                    if best is not None:
                        payload, decoded[k], ratio, saved, ints = trials[best]
                        if best == "edited":
                            edited.append(group)
                        else:
                            interpolated += 1
                if codes is not None:
                    _count(codes, *ints)
                saved_bits += saved
                if give_up_below and k >= 2 and 2 * saved_bits * len(frames) < give_up_below * (k + 1):
                    return None, saved_bits
                data += owv_stream.chunk("FRAM", payload)
                flags = _frame_flags(payload)
                infos.append(LayerInfo(k, intra, ratio, len(payload) + 12, len(data),
                                       handle_predicted=bool(flags & _HANDLES), interpolated=bool(flags & _INTERPOLATED)))
            if progress:
                progress((k + 1) / len(frames), f"layer {k + 1} of {len(frames)}")
        head = bytearray(owv_stream.header_bytes() + owv_stream.chunk("SEQH", _header_payload(header)))
        imaged = any(info.image_ratio for info in infos)
        mesh = owv_stream.chunk("MESH", self.mesh_payload if imaged else self.bare_mesh_payload)
        head += mesh
        handle_chunk = owv_stream.chunk("HNDL", handles_payload(handles, edited, interpolated)) if edited or interpolated else b""
        head += handle_chunk
        for info in infos:
            info.end += len(head)
        return EncodedSequence(bytes(head + data), header, infos, decoded, len(mesh), len(handle_chunk),
                               len(handles["edited"]) if handle_chunk else 0, schedule=tuple(schedule)), saved_bits

    def _code_with_handles(self, k, predictor, rest, group, coefficients, linear, target, step, image_ratios,
                           smoothed, editable=True, interpolable=True, eighths=8, learned=None):
        """Layer ``k`` coded on each handle prediction: ``{"edited": …, "interpolated": …}``, each
        what :meth:`_code_residual` returns, or None where that prediction is not available.

        Edited: the handles' offsets from the ``linear`` prediction in ``HANDLE_STEP_RATIO``
        steps, and the group's rest layer edited onto them (``editable``: whether to try; None
        also when the rest layer cannot be edited). Interpolated (``interpolable``: whether to
        try): the offsets, in ``INTERPOLATED_STEP_RATIO`` steps, whose interpolating field best
        fits what the linear prediction misses, in least squares, and the linear prediction plus
        that field (None past the interpolation's bounds, or for handles it cannot interpolate)."""
        trials = {"edited": None, "interpolated": None}
        if editable:
            handles, edited_step = predictor.handles["edited"], step * HANDLE_STEP_RATIO
            offsets = np.rint((target[handles] - linear[handles]) / edited_step).astype(np.int64)
            try:
                edit = predictor.predict(group, rest, linear, offsets, edited_step)
            except (ValueError, RuntimeError):  # collapsed triangles in the group's rest layer
                pass
            else:
                trials["edited"] = self._code_residual(k, False, coefficients, edit, target, step, image_ratios,
                                                       offsets, smoothed=smoothed, eighths=eighths, learned=learned)
        if not interpolable:
            return trials
        try:
            interpolation = predictor.interpolation(rest, strict=True)
        except ValueError:
            return trials
        interpolated_step = step * INTERPOLATED_STEP_RATIO
        offsets = np.rint(interpolation.fit(target - linear) / interpolated_step)
        if np.abs(offsets).max(initial=0) < 2 ** 31:
            offsets = offsets.astype(np.int64)
            field = linear + interpolation.field(offsets * interpolated_step)
            trials["interpolated"] = self._code_residual(k, False, coefficients, field, target, step, image_ratios,
                                                         offsets, smoothed=smoothed, interpolated=True,
                                                         eighths=eighths, learned=learned)
        return trials

    def _code_residual(self, k, intra, coefficients, prediction, target, step, image_ratios, offsets=None,
                       fine=False, smoothed=False, interpolated=False, eighths=8, learned=None):
        """The cheapest of: vertex residual only, or an image layer at each ratio plus the rest.

        Candidates are ranked by an entropy estimate, so only the chosen one is packed; an intra
        layer also packs its positions, predicted across the mesh, and keeps them if smaller.
        Returns the payload, the decoded layer, the image ratio (0: none), the bits the image
        saved and the vertex residual's ints (n, 3) with the ints (n, 3) sent against their
        neighbours' in their place (None: sent as they are); ``learned``: the layer's
        :func:`_learned_codes` (None: none).
        ``offsets`` (h, 3): the handle offsets a handle prediction was made from; ``fine``: quantize
        at ``KEY_STEP_RATIO · step`` (an inter stream's intra layers); ``smoothed``: the predictor
        combines smoothed references (:func:`_differences`); ``interpolated``: ``offsets`` are
        interpolated, not edited onto; ``eighths``: ``step`` in eighths of the header's, which
        the layer sends unless it is 8.
        """
        step = step * KEY_STEP_RATIO if fine else step
        residual = target - prediction
        qv = _vertex_ints(residual / step)
        candidates = [(_estimated_bits(qv), 0.0, None, qv)]
        analysed = wavelet_codec.analyze(self.B @ residual, self.lay, np.zeros(3)) if image_ratios else None
        for ratio in sorted(image_ratios, reverse=True):  # coarse to fine, while the estimate improves
            image_step = float(np.float32(ratio * step))
            q = np.rint(analysed / image_step).astype(np.int64)
            if not q.any():
                continue
            approximation = self.R @ wavelet_codec.synthesize(q * image_step, self.lay, np.zeros(3))
            qv = _vertex_ints((residual - approximation) / step)
            bits = _estimated_bits(q) + _estimated_bits(qv)
            if len(candidates) > 1 and bits > candidates[-1][0]:
                break
            candidates.append((bits, ratio, (image_step, q, approximation), qv))
        bits, ratio, image, qv = min(candidates, key=lambda c: c[0])
        plain_codes, against_codes, activity = learned or (None, None, None)
        vertex_block = int_blocks.pack_ints(qv.ravel(), learned=plain_codes, last=True, activity=activity)
        weight, sent = 0, None
        if not intra and self.neighbours is not None and NEIGHBOUR_WEIGHTS:  # or against the neighbours'
            estimate, eighths_of_mean, against = min(  # packed only if its estimate promises a gain
                (_estimated_bits(r), w, r)
                for w, r in zip(NEIGHBOUR_WEIGHTS, self.neighbours.residuals(qv, NEIGHBOUR_WEIGHTS)))
            if estimate < _estimated_bits(qv):
                block = int_blocks.pack_ints(against.ravel(), learned=against_codes, last=True, activity=activity)
                if len(block) + 1 < len(vertex_block):
                    vertex_block, weight, sent = block, eighths_of_mean, against
        flags = ((_INTRA if intra else 0) | (_IMAGE if ratio else 0) | (_HANDLES if offsets is not None else 0)
                 | (_FINE if fine else 0) | (_SMOOTHED if smoothed else 0) | (_INTERPOLATED if interpolated else 0))
        payload = _layer_head(k, flags, eighths, weight)
        if coefficients.size:  # one column's three channels after another
            payload += int_blocks.pack_ints(coefficients.T)
        if offsets is not None:
            payload += int_blocks.pack_ints(offsets.ravel())
        approximation = 0.0
        if image is not None:
            image_step, q, approximation = image
            payload += struct.pack("<f", image_step) + int_blocks.pack_ints(q)
        payload += vertex_block
        decoded = prediction + approximation + qv * step
        if intra and self.positions is not None:
            q = np.rint(residual / step)
            if np.abs(q).max(initial=0) <= MAX_MAGNITUDE:
                q = q.astype(np.int64)
                positions = (_layer_head(k, _INTRA | _POSITIONS | (_FINE if fine else 0), eighths)
                             + int_blocks.pack_ints(self.positions.residuals(q).ravel(), last=True))
                if len(positions) < len(payload):
                    return positions, prediction + q * step, 0.0, 0.0, (q, None)
        return payload, decoded, ratio, candidates[0][0] - bits, (qv, sent)


def _estimated_bits(values, block=4096):
    """Sum over blocks of ``values`` of their empirical entropy: a quick stand-in for the packed size."""
    values = np.asarray(values, dtype=np.int64).ravel()
    if not len(values):
        return 0.0
    low = values.min()
    span = int(values.max() - low) + 1
    blocks = -(-len(values) // block)
    keys = values - low  # then each block's values in its own range of span keys
    keys += np.repeat(np.arange(blocks, dtype=np.int64) * span, block)[:len(values)]
    counts = np.bincount(keys, minlength=blocks * span).reshape(blocks, span).astype(np.float64)
    shares = counts / counts.sum(axis=1, keepdims=True)
    used = counts > 0
    return float(-np.sum(counts[used] * np.log2(shares[used])))


def _is_intra(k, header):
    return k == 0 or header.mode == "intra" or (header.key_interval and k % header.key_interval == 0)


def _group_offset(k, header):
    """How many layers past its group's intra layer layer ``k`` is."""
    return k % header.key_interval if header.key_interval else k


def _layer_head(k, flags, eighths, neighbour_weight=0):
    """A FRAM payload's head: its flags, the layer (varint), (flag ``_SCALED``) its step in
    eighths of the header's when that is not 8, and (an inter layer's flag ``_POSITIONS``) the
    weight in eighths of the neighbours' mean its vertex ints are sent against. (Before format
    version 17: the layer as a u32, the flags, and a byte of the predictor's coefficients per
    channel, which the layer's references and flags imply.)"""
    flags |= (_SCALED if eighths != 8 else 0) | (_POSITIONS if neighbour_weight else 0)
    return (bytes([flags]) + varint.encode([k]) + (bytes([eighths]) if eighths != 8 else b"")
            + (bytes([neighbour_weight]) if neighbour_weight else b""))


def _frame_flags(payload, version=owv_stream.VERSION):
    """A FRAM payload's flags (0 for one too short to hold them, which its decoding refuses)."""
    at = 0 if version >= _COMPACT_LAYERS else 4
    return payload[at] if len(payload) > at else 0


def _learned_codes(learned, intra, eighths):
    """What a layer at ``eighths`` learns from its group's earlier layers, kept in ``learned``
    ({eighths: codes, None: activity}, which an intra layer empties: its group starts afresh):
    the :class:`int_blocks.LearnedCodes` of plain vertex-int blocks at that step, those (format version
    19) of blocks sent against the neighbours' ints, and the group's :class:`int_blocks.Activity` (format
    version 20); None for an intra layer."""
    if intra:
        learned.clear()
        return None
    activity = learned.setdefault(None, int_blocks.Activity())
    return learned.setdefault(eighths, (int_blocks.LearnedCodes(), int_blocks.LearnedCodes(), activity))


def _count(codes, ints, against=None):
    """Count a layer's vertex ints (n, 3) in its :func:`_learned_codes`, the ints it sent
    against its neighbours' (None: none) in the second, and what it sent in the activity."""
    codes[0].add(ints)
    if against is not None:
        codes[1].add(against)
    codes[2].add(ints if against is None else against)


# --- stream --------------------------------------------------------------------------------

def _header_payload(h):
    name = h.wavelet.encode("ascii")
    return (struct.pack("<IIHBB", h.vertices, h.layers, h.size, h.levels, len(name)) + name
            + struct.pack("<d3d", h.step, *h.centre)
            + struct.pack("<BIBifB", MODES.index(h.mode), h.key_interval, h.references, h.frame_start, h.fps,
                          h.smoothing))


def _read_header(payload, version=owv_stream.VERSION):
    r = Reader(payload, "sequence header")
    vertices, layers, size, levels, name_length = r.unpack("<IIHBB")
    try:
        wavelet = r.take(name_length).decode("ascii")
    except UnicodeDecodeError:
        raise OwvError("sequence header names an unreadable wavelet") from None
    step, *centre = r.unpack("<d3d")
    mode, key_interval, references, frame_start, fps = r.unpack("<BIBif")
    (smoothing,) = r.unpack("<B") if version >= 5 else (0,)
    try:
        check_image_size(size)
        lay = wavelet_codec.layout(size, wavelet, levels)
    except ValueError as error:
        raise OwvError(f"sequence header: {error}") from None
    if not (np.isfinite(step) and step > 0) or not np.isfinite(centre).all() or not (np.isfinite(fps) and fps > 0):
        raise OwvError("sequence header has a non-finite or non-positive step, centre or frame rate")
    if vertices > compress.MAX_VERTICES or not 1 <= layers <= MAX_LAYERS or vertices * layers > MAX_VERTEX_LAYERS:
        raise OwvError(f"sequence header claims {vertices} vertices and {layers} layers "
                       f"(limits {compress.MAX_VERTICES}, {MAX_LAYERS}, {MAX_VERTEX_LAYERS} vertices × layers)")
    if mode >= len(MODES) or not 1 <= references <= MAX_REFERENCES or smoothing > MAX_SMOOTHING:
        raise OwvError(f"sequence header has mode {mode}, {references} references and {smoothing} smoothing passes")
    header = SequenceHeader(vertices, layers, size, wavelet, levels, step, np.array(centre), MODES[mode],
                            key_interval, references, frame_start, fps, smoothing)
    return header, lay


@one_blas_thread
def decode_sequence(data, progress=None):
    """Decode a sequence stream (or a prefix that ends at a layer) into every layer present.

    Raises :class:`OwvError` for anything malformed, truncated or out of bounds.
    """
    chunks = owv_stream.read_chunks(data)
    if not chunks or chunks[0][0] != "SEQH":
        raise OwvError("stream has no sequence header chunk")
    version = owv_stream.version_of(data)
    header, lay = _read_header(chunks[0][1], version)
    if len(chunks) < 2 or chunks[1][0] != "MESH":
        raise OwvError("sequence stream has no mesh chunk after its header")
    faces, uv = mesh_chunk.decode_mesh(chunks[1][1], header.vertices, version, positions_optional=True)
    n = header.vertices
    predictor = None
    if len(chunks) > 2 and chunks[2][0] == "HNDL":
        predictor = HandlePredictor(_read_handles(chunks[2][1], n, version), faces)
    frame_chunks = chunks[3:] if predictor else chunks[2:]
    if len(frame_chunks) > header.layers or any(kind not in ("FRAM", "MODL") for kind, _, _ in frame_chunks):
        raise OwvError(f"sequence stream has chunks other than its {header.layers} layer chunks")
    if not frame_chunks:
        raise OwvError("sequence stream holds no layer")
    model_coded = {}  # every model is read and its cost bounded before any layer is decoded
    edited = []  # the group of each layer predicted by Laplacian editing
    interpolated = 0  # layers that interpolate their handle offsets
    for k, (kind, payload, _) in enumerate(frame_chunks):
        if kind == "MODL":
            model = model_layers.read(payload, k, n, model_coded, version)
            if _is_intra(k, header) or model.reference in model_coded:
                raise OwvError(f"layer {k} is model-coded where the stream needs geometry")
            model_coded[k] = model
        elif _frame_flags(payload, version) & _HANDLES:
            if predictor is None or _is_intra(k, header):
                raise OwvError(f"layer {k} asks for a handle prediction the stream cannot give "
                               "(an intra layer, or no HNDL chunk)")
            if version >= _INTERPOLATED_HANDLES and _frame_flags(payload, version) & _INTERPOLATED:
                interpolated += 1
            else:
                edited.append(_reference_indices(k, header)[0])
    too_costly = solve_budget_problem(n, model_coded.values(), edited) or (
        interpolated and handle_interpolation.size_problem(n, len(predictor.handles["interpolated"]), interpolated))
    if too_costly:
        raise OwvError(too_costly)
    R = readback_matrix_uv(uv, header.size) if uv is not None else None  # None: no layer has an image part
    flagged = [bool(_frame_flags(payload, version) & _INTRA) for kind, payload, _ in frame_chunks  # flag 32: intra?
               if kind == "FRAM" and _frame_flags(payload, version) & _POSITIONS] if version >= _PREDICTED_POSITIONS else []
    coloured = version >= _COLOURED_NEIGHBOURS
    positions = neighbours = None  # the predictors of flag 32 on intra layers, and on inter ones
    graph = vertex_adjacency(n, faces) if flagged else None
    if any(intra or not coloured for intra in flagged):
        positions = _positions_predictor(n, faces, graph)
        if positions is None:
            raise OwvError(f"sequence stream predicts positions over more than {mesh_chunk.max_levels(n)} "
                           "breadth-first levels of its mesh")
        neighbours = NeighbourMeans(graph, positions.tick)  # version 18's, by level
    if coloured and not all(flagged):
        neighbours = _neighbour_means(graph)
        if neighbours is None:
            raise OwvError(f"sequence stream predicts vertex ints over a colouring of its mesh that takes more "
                           f"than {mesh_chunk.max_levels(n)} rounds")
    smoother = (layer_predictor.Smoother(faces, n, header.smoothing) if header.smoothing and header.mode == "inter"
                else None)
    frames = np.empty((len(frame_chunks), n, 3))
    deformers = {}
    learned = {}  # as the encoder keeps them (format versions 17 and 20)
    for k, (kind, payload, _) in enumerate(frame_chunks):
        if kind == "MODL":
            model = model_coded[k]
            try:
                frames[k] = model_layers.regenerate(model, frames[model.reference], faces, deformers)
            except (ValueError, RuntimeError, np.linalg.LinAlgError) as error:  # RuntimeError: a singular system
                raise OwvError(f"model layer {k}: {error}") from None
            if not np.isfinite(frames[k]).all():
                raise OwvError(f"model layer {k} regenerates to non-finite positions")
        else:
            with np.errstate(over="ignore", invalid="ignore"):  # overflowing layers are refused inside
                frames[k] = _decode_layer(payload, k, header, lay, R, frames, model_coded, predictor, smoother,
                                          version, (positions, neighbours), learned)
        if progress:
            progress((k + 1) / len(frame_chunks), f"layer {k + 1} of {len(frame_chunks)}")
    return DecodedSequence(header, frames, faces, uv)


def _read_handles(payload, n, version):
    """{kind: handles} from an HNDL payload: one list for both kinds, or (format
    ``_HANDLES_BY_KIND`` on) the edited layers' and then the interpolated ones'."""
    r = Reader(payload, "handles")
    read = read_handle_set if version >= _COMPACT_LAYERS else model_layers.read_indices
    lists = [read(r, n)]
    if version >= _HANDLES_BY_KIND and r.offset < len(payload):
        lists.append(read(r, n))
    for handles in lists:
        if not 1 <= len(handles) <= MAX_HANDLES:
            raise OwvError(f"handles chunk lists {len(handles)} handles (1 … {MAX_HANDLES})")
    if r.offset != len(payload):
        raise OwvError(f"handles chunk has {len(payload) - r.offset} trailing bytes")
    return {"edited": lists[0], "interpolated": lists[-1]}


def _positions_predictor(n, faces, graph):
    """The parallelogram predictor of intra layers' positions (``graph``: the faces'
    :func:`topology.vertex_adjacency`), or None for a mesh whose breadth-first levels a decoder
    would walk for too long (a long strip)."""
    predictor = ParallelogramPredictor(n, faces, graph)
    return predictor if predictor.levels <= mesh_chunk.max_levels(n) else None


def _neighbour_means(graph):
    """The :class:`parallelogram.NeighbourMeans` of inter layers' ints (format version 19) over
    a mesh's ``graph``, or None for a mesh whose colouring takes more rounds than a decoder walks levels."""
    return coloured_means(graph, mesh_chunk.max_levels(graph.shape[0]))


def _decode_layer(payload, k, header, lay, R, frames, model_coded, predictor, smoother, version, flagged, learned):
    """Layer ``k`` (n, 3) from its FRAM payload in a stream of format ``version``;
    ``flagged``: the predictors of flag 32, the stream's :func:`_positions_predictor` for intra
    layers and its :class:`parallelogram.NeighbourMeans` for inter ones (None if no layer needs it);
    ``learned``: the stream's {eighths: :func:`_learned_codes`} (format version 17), which the layer updates."""
    r = Reader(payload, f"layer {k}")
    compact = version >= _COMPACT_LAYERS
    if compact:
        (flags,), index, p = r.unpack("<B"), r.varint(), None
    else:
        index, flags, p = r.unpack("<IBB")
    if index != k:
        raise OwvError(f"layer chunk {k} says it is layer {index} (chunks out of order)")
    intra = bool(flags & _INTRA)
    smoothed = bool(flags & _SMOOTHED)
    known = (_INTRA | _IMAGE | _HANDLES | _FINE | _SMOOTHED | (_POSITIONS if version >= _PREDICTED_POSITIONS else 0)
             | (_INTERPOLATED if version >= _INTERPOLATED_HANDLES else 0)
             | (_SCALED if version >= _STEP_SCHEDULES else 0))
    if (intra != bool(_is_intra(k, header)) or flags & ~known
            or bool(flags & _FINE) != (intra and header.mode == "inter") or (smoothed and (intra or smoother is None))
            or (flags & _POSITIONS and intra and flags & (_IMAGE | _HANDLES))
            or (flags & _POSITIONS and not intra and version < _NEIGHBOUR_INTS)
            or (flags & _INTERPOLATED and not flags & _HANDLES)):
        raise OwvError(f"layer {k} has flags {flags}, which this stream's mode does not allow")
    eighths = r.unpack("<B")[0] if flags & _SCALED else 8
    if not 1 <= eighths <= MAX_STEP_EIGHTHS or (flags & _SCALED and eighths == 8):
        raise OwvError(f"layer {k} scales its step by {eighths} eighths (1 … {MAX_STEP_EIGHTHS}, 8 unsent)")
    neighbour_weight = 0  # the eighths of the neighbours' mean the vertex ints are sent against (0: none)
    if flags & _POSITIONS and not intra:
        (neighbour_weight,) = r.unpack("<B")
        if not 1 <= neighbour_weight <= 8:
            raise OwvError(f"layer {k} weighs its neighbours' ints by {neighbour_weight} eighths (1 … 8)")
    layer_step = header.step * eighths / 8
    refs = [] if intra else _reference_indices(k, header, model_coded)
    codes = _learned_codes(learned, intra, eighths) if compact else None
    if p is not None and p != (0 if intra else len(refs) + 3 + smoothed):
        raise OwvError(f"layer {k} has {p} predictor coefficients per channel")
    if smoother is not None and not intra:
        smoother.keep_only(refs)
    used = smoother if smoothed else None
    if version < _QUANTIZED_COEFFICIENTS:
        coefficients = np.frombuffer(r.take(12 * p), dtype="<f4").reshape(3, p)
    elif refs:
        p = len(refs) + 3 + smoothed
        steps = layer_predictor.coefficient_steps(refs, frames, layer_step, used)
        coefficients = int_blocks.unpack_ints(r, 3 * p, version).reshape(p, 3).T * steps
    else:
        coefficients = np.zeros((3, 0))
    if not np.isfinite(coefficients).all():
        raise OwvError(f"layer {k} has non-finite predictor coefficients")
    step = layer_step * (KEY_STEP_RATIO if flags & _FINE else 1)
    if flags & _POSITIONS and intra:
        try:
            q = int_blocks.unpack_ints(r, 3 * header.vertices, version, last=compact)
            q = flagged[0].positions(q.reshape(-1, 3))
        except ValueError as error:
            raise OwvError(f"layer {k}: {error}") from None
        if r.offset != len(payload):
            raise OwvError(f"layer {k} has {len(payload) - r.offset} trailing bytes")
        return np.broadcast_to(header.centre, (header.vertices, 3)) + q * step
    V = (np.broadcast_to(header.centre, (header.vertices, 3)).copy() if intra
         else layer_predictor.apply_predictor(refs, frames, coefficients, used))
    if flags & _HANDLES:  # the pre-pass made sure the stream has handles and the layer is inter
        kind = "interpolated" if flags & _INTERPOLATED else "edited"
        offsets = int_blocks.unpack_ints(r, 3 * len(predictor.handles[kind]), version).reshape(-1, 3)
        predict, ratio = predictor.predict, HANDLE_STEP_RATIO
        if kind == "interpolated":
            predict = predictor.interpolate
            ratio = INTERPOLATED_STEP_RATIO if version >= _HALF_STEP_INTERPOLATION else HANDLE_STEP_RATIO
        try:
            V = predict(refs[0], frames[refs[0]], V, offsets, layer_step * ratio)
        except (ValueError, RuntimeError) as error:
            raise OwvError(f"layer {k} cannot be handle-predicted: {error}") from None
    if flags & _IMAGE:
        if R is None:
            raise OwvError(f"layer {k} has an image part, but the stream sends no unfolded positions")
        (image_step,) = r.unpack("<f")
        if not (np.isfinite(image_step) and image_step > 0):
            raise OwvError(f"layer {k} has an invalid image quantizer step")
        q = int_blocks.unpack_ints(r, lay.count, version)
        V += R @ wavelet_codec.synthesize(q * float(image_step), lay, np.zeros(3))
    if codes is None or (neighbour_weight and version < _LEARNED_AGAINST):
        block_codes = None
    else:
        block_codes = codes[1 if neighbour_weight else 0]
    activity = codes[2] if codes is not None and version >= _BLOCKS_BY_ACTIVITY else None
    q = against = int_blocks.unpack_ints(r, 3 * header.vertices, version, learned=block_codes, last=compact,
                                         activity=activity)
    if neighbour_weight:
        try:
            q = flagged[1].undo(q.reshape(-1, 3), neighbour_weight)
        except ValueError as error:
            raise OwvError(f"layer {k}: {error}") from None
    if codes is not None:
        _count(codes, q, against if neighbour_weight else None)
    V += q.reshape(-1, 3) * step
    if r.offset != len(payload):
        raise OwvError(f"layer {k} has {len(payload) - r.offset} trailing bytes")
    if not np.isfinite(V).all():
        raise OwvError(f"layer {k} decodes to non-finite positions (its steps or coefficients overflow)")
    return V
