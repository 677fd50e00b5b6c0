"""Geometry-image compression into a progressive ``.owv`` stream, and its decoding.

Stream: ``HEAD`` (image size, wavelet, levels, quantizer step, centre, bounding box, vertex
count, kept fraction per layer), optionally ``MESH`` (connectivity and each vertex's unfolded
position, for decoders without the .blend), then one ``LAYR`` chunk per layer. Any prefix of
the stream that ends at a layer chunk decodes to that layer.
"""

import struct
from dataclasses import dataclass, field

import numpy as np

from . import mesh_chunk, owv_stream, wavelet_codec
from .bake import readback_matrix_uv
from .octahedral import check_image_size
from .owv_stream import OwvError, Reader
from .threads import one_blas_thread

DEFAULT_KEEP = (2.0, 5.0, 10.0, 20.0)
DEFAULT_QUANT_BITS = 12
MAX_VERTICES = 1 << 22  # 4,194,304: beyond what parameterization handles, and it caps what a hostile header can claim
MAX_LAYERS = 64


@dataclass
class StreamHeader:
    size: int
    wavelet: str
    levels: int
    step: float
    centre: np.ndarray
    bbox_min: np.ndarray
    bbox_max: np.ndarray
    vertices: int
    keep: list


@dataclass
class Encoded:
    data: bytes
    layer_ends: list  # byte length of the prefix that decodes to each layer
    header: StreamHeader
    layer_counts: list  # coefficients kept up to and including each layer
    quant_bits: int  # the quantizer step is the bounding-box diagonal / 2^quant_bits


@dataclass
class Decoded:
    header: StreamHeader
    layers: int  # layer chunks present in the stream
    positions: np.ndarray  # geometry image (size², 3) of the requested layer
    faces: np.ndarray = None  # (m, 3) from a self-contained stream
    uv: np.ndarray = None  # (n, 2) unfolded vertex positions from a self-contained stream
    layer_positions: list = field(default_factory=list)

    def original_mesh(self):
        """Vertices in the input's order, read back at each vertex's unfolded position."""
        if self.uv is None:
            raise OwvError("this stream is not self-contained: it has no connectivity or vertex positions")
        return readback_matrix_uv(self.uv, self.header.size) @ self.positions, self.faces


def _header_payload(h):
    name = h.wavelet.encode("ascii")
    return (struct.pack("<HBB", h.size, h.levels, len(name)) + name + struct.pack("<d", h.step)
            + struct.pack("<9d", *h.centre, *h.bbox_min, *h.bbox_max)
            + struct.pack("<IB", h.vertices, len(h.keep)) + struct.pack(f"<{len(h.keep)}f", *h.keep))


def _read_header(payload):
    r = Reader(payload, "header")
    size, levels, name_length = r.unpack("<HBB")
    try:
        wavelet = r.take(name_length).decode("ascii")
    except UnicodeDecodeError:
        raise OwvError("header names an unreadable wavelet") from None
    (step,) = r.unpack("<d")
    numbers = np.array(r.unpack("<9d"))
    vertices, count = r.unpack("<IB")
    keep = list(r.unpack(f"<{count}f"))
    try:
        check_image_size(size)
        lay = wavelet_codec.layout(size, wavelet, levels)
    except ValueError as error:
        raise OwvError(f"header: {error}") from None
    if not (np.isfinite(step) and step > 0) or not np.isfinite(numbers).all():
        raise OwvError("header has a non-finite or non-positive quantizer or bounding box")
    if vertices > MAX_VERTICES or count > MAX_LAYERS:
        raise OwvError(f"header claims {vertices} vertices and {count} layers (limits {MAX_VERTICES}, {MAX_LAYERS})")
    header = StreamHeader(size, wavelet, levels, step, numbers[:3], numbers[3:6], numbers[6:], vertices, keep)
    return header, lay


def quantizer(V, quant_bits):
    """Centre subtracted before the transform and quantizer step: box centre, diagonal / 2^bits."""
    lo, hi = V.min(axis=0), V.max(axis=0)
    return 0.5 * (lo + hi), float(np.linalg.norm(hi - lo)) / 2 ** quant_bits


@one_blas_thread
def encode(V, positions, size, keep=DEFAULT_KEEP, quant_bits=DEFAULT_QUANT_BITS, wavelet=wavelet_codec.WAVELET,
           levels=None, mesh=None, counts=None):
    """Compress a geometry image.

    Parameters
    ----------
    V : (n, 3) float           the original vertices (bounding box, quantizer scale, vertex count)
    positions : (size², 3)     the geometry image
    keep : sequence of float   kept percentage of the coefficients per layer, increasing
    quant_bits : int           quantizer step = bounding-box diagonal / 2^bits
    mesh : (F, UV) or None     connectivity and unfolded vertex positions for a self-contained stream
    counts : list of int or None
        Coefficients per layer instead of ``keep`` (used by rate control).

    Returns
    -------
    Encoded
    """
    V = np.asarray(V, dtype=np.float64)
    keep = [float(k) for k in keep]
    if not keep or any(k <= 0 or k > 100 for k in keep) or any(b <= a for a, b in zip(keep, keep[1:])):
        raise ValueError("kept percentages must increase, each in (0, 100]")
    if not 4 <= quant_bits <= 30:
        raise ValueError("quantizer bits must be between 4 and 30")
    if len(V) > MAX_VERTICES:
        raise ValueError(f"a stream holds at most {MAX_VERTICES:,} vertices; this mesh has {len(V):,}")
    lay = wavelet_codec.layout(size, wavelet, levels)
    lo, hi = V.min(axis=0), V.max(axis=0)
    centre, step = quantizer(V, quant_bits)
    q, order = wavelet_codec.ranked_quantized(wavelet_codec.analyze(positions, lay, centre), step)
    if counts is None:
        counts = [min(int(round(k / 100 * lay.count)), len(order)) for k in keep]
    header = StreamHeader(size, lay.wavelet, lay.levels, step, centre, lo, hi, len(V), keep)
    data = owv_stream.header_bytes() + owv_stream.chunk("HEAD", _header_payload(header))
    if mesh is not None:
        data += owv_stream.chunk("MESH", mesh_chunk.encode_mesh(*mesh))
    ends, kept, start = [], [], 0
    for index, count in enumerate(counts):
        chosen = order[start:count]
        data += owv_stream.chunk("LAYR", wavelet_codec.layer_payload(index, chosen, q[chosen]))
        ends.append(len(data))
        start = max(start, count)
        kept.append(start)
    return Encoded(data, ends, header, kept, quant_bits)


@one_blas_thread
def decode(data, layer=None, all_layers=False):
    """Decode a stream (or a prefix of one) to the geometry image of ``layer``.

    ``layer`` counts from 0; None means the last layer present. Raises :class:`OwvError`
    for anything malformed, truncated or out of bounds.
    """
    chunks = owv_stream.read_chunks(data)
    if not chunks or chunks[0][0] != "HEAD":
        raise OwvError("stream has no header chunk")
    header, lay = _read_header(chunks[0][1])
    faces = uv = None
    vector = np.zeros(lay.count, dtype=np.int64)
    snapshots, layers = [], 0
    for kind, payload, _ in chunks[1:]:
        if kind == "MESH":
            faces, uv = mesh_chunk.decode_mesh(payload, header.vertices, owv_stream.version_of(data))
        elif kind == "LAYR":
            if layer is not None and layers > layer:
                break
            positions, values = wavelet_codec.read_layer(payload, lay.count, layers)
            vector[positions] = values
            layers += 1
            if all_layers:
                snapshots.append(_synthesize(vector, header, lay))
        else:
            raise OwvError(f"unknown chunk type '{kind}'")
    present = sum(kind == "LAYR" for kind, _, _ in chunks)
    if layer is not None and layer >= present:
        raise OwvError(f"layer {layer} requested, the stream holds {present}")
    image = snapshots[-1] if all_layers and snapshots else _synthesize(vector, header, lay)
    return Decoded(header, present, image, faces, uv, snapshots)


def _synthesize(coefficients, header, lay):
    with np.errstate(over="ignore", invalid="ignore"):
        image = wavelet_codec.synthesize(coefficients * header.step, lay, header.centre)
    if not np.isfinite(image).all():
        raise OwvError("the stream's coefficients decode to non-finite positions (they overflow its quantizer)")
    return image
