"""Progressive wavelet coding of a geometry image (DESIGN §Pipeline 4).

Each xyz channel (minus the bounding-box centre) goes through ``pywt.wavedec2`` with symmetric
extension, which matches the octahedral border's mirror symmetry. All coefficients are
quantized with one uniform step (rounding: magnitudes below half a step become zero), ranked
by magnitude, and cut into nested layers: layer ``k`` holds the coefficients ranked between
the kept counts of layers ``k-1`` and ``k``, so every layer refines the previous ones and the
stream of a coarse layer is a prefix of the stream of a finer one. A layer's payload is the
gaps between its coefficients' positions and their zigzag values, as varints, each packed
with raw LZMA2.
"""

import struct
from dataclasses import dataclass

import numpy as np
import pywt

from . import varint
from .owv_stream import OwvError, Reader

WAVELET = "bior4.4"
MAX_LEVELS = 12
MAX_BYTES_PER_VARINT = varint.MAX_BYTES


@dataclass
class Layout:
    """Where the coefficients of one channel sit (fixed by size, wavelet and levels).

    The coefficient vector holds the subbands from coarse to fine (pywt's ``wavedec2`` order:
    approximation, then per level the horizontal, vertical and diagonal details), each in row
    order with the three channels interleaved, so neighbours in the vector are alike.
    ``shapes`` lists those subbands' (rows, columns) and ``ends`` where each ends in the vector.
    """

    size: int
    wavelet: str
    levels: int
    shapes: list
    ends: np.ndarray

    @property
    def count(self):
        """Coefficients over the three channels."""
        return int(self.ends[-1])


def layout(size, wavelet=WAVELET, levels=None):
    """The coefficient layout of a ``size × size`` channel (levels default to the maximum)."""
    if wavelet not in pywt.wavelist(kind="discrete"):
        raise ValueError(f"unknown wavelet '{wavelet}'")
    top = pywt.dwt_max_level(size, pywt.Wavelet(wavelet).dec_len)
    levels = top if levels is None else int(levels)
    if not 1 <= levels <= min(top, MAX_LEVELS):
        raise ValueError(f"wavelet levels must be between 1 and {min(top, MAX_LEVELS)} for {size}² and {wavelet}")
    coefficients = pywt.wavedec2(np.zeros((size, size)), wavelet, mode="symmetric", level=levels)
    shapes = [coefficients[0].shape] + [band.shape for detail in coefficients[1:] for band in detail]
    return Layout(size, wavelet, levels, shapes, np.cumsum([3 * h * w for h, w in shapes]))


def analyze(positions, lay, centre):
    """Geometry image (size², 3) → coefficient vector (3·K,), channels interleaved (see Layout)."""
    image = (np.asarray(positions, dtype=np.float64) - centre).reshape(lay.size, lay.size, 3)
    # The three channels in one transform along the image axes: 1.5× faster than one per channel.
    coefficients = pywt.wavedec2(image, lay.wavelet, mode="symmetric", level=lay.levels, axes=(0, 1))
    return np.concatenate([coefficients[0].ravel()] + [band.ravel() for detail in coefficients[1:] for band in detail])


def synthesize(vector, lay, centre):
    """Coefficient vector (3·K,) → geometry image (size², 3)."""
    parts = np.split(np.asarray(vector, dtype=np.float64), lay.ends[:-1])
    image = parts[0].reshape(*lay.shapes[0], 3)
    for first in range(1, len(parts), 3):  # pywt.waverec2, level by level
        h, w = lay.shapes[first]
        # An all-zero subband goes in as None, so pywt skips its filtering: the same image (it
        # only added zeros), a third faster for a sequence's residuals, whose fine subbands are empty.
        details = tuple(part.reshape(h, w, 3) if part.any() else None for part in parts[first:first + 3])
        image = pywt.idwt2((image[:h, :w], details), lay.wavelet, mode="symmetric", axes=(0, 1))
    image = image[:lay.size, :lay.size].reshape(-1, 3)  # the last level may be a pixel larger
    image += centre  # in place: the image is pywt's new array or a copy of it
    return image


def ranked_quantized(vector, step):
    """Quantized coefficients (int64) and the ranking of the nonzero ones, largest first."""
    q = np.rint(np.asarray(vector) / step).astype(np.int64)
    nonzero = np.flatnonzero(q)
    order = nonzero[np.argsort(-np.abs(q[nonzero]), kind="stable")]
    return q, order


def layer_payload(index, positions, values):
    """Bytes of one layer: its coefficients' positions (sorted) and quantized values."""
    order = np.argsort(positions, kind="stable")
    positions, values = positions[order], values[order]
    gaps = np.diff(np.concatenate([[-1], positions])) - 1
    packed_positions = varint.pack(varint.encode(gaps.astype(np.uint64)))
    packed_values = varint.pack(varint.encode(varint.zigzag(values)))
    return (struct.pack("<HI", index, len(positions)) + struct.pack("<I", len(packed_positions)) + packed_positions
            + struct.pack("<I", len(packed_values)) + packed_values)


def read_layer(payload, total, expected_index):
    """Positions and values of one layer payload, every field checked against ``total``."""
    reader = Reader(payload, "layer")
    index, count = reader.unpack("<HI")
    if index != expected_index:
        raise OwvError(f"layer chunk {expected_index} says it is layer {index} (chunks out of order)")
    if count > total:
        raise OwvError(f"layer {index} claims {count} coefficients, more than the image's {total}")
    try:
        gaps = varint.decode(varint.unpack(reader.blob(), MAX_BYTES_PER_VARINT * count), count)
        values = varint.unzigzag(varint.decode(varint.unpack(reader.blob(), MAX_BYTES_PER_VARINT * count), count))
    except ValueError as error:
        raise OwvError(f"layer {index}: {error}") from None
    positions = np.cumsum(gaps.astype(np.int64) + 1) - 1
    if count and (gaps.max() >= total or positions[-1] >= total):
        raise OwvError(f"layer {index} addresses a coefficient beyond the image's {total}")
    return positions, values

