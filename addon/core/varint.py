"""Vectorized LEB128 varints and zigzag signs, plus raw-LZMA packing, for stream payloads."""

import lzma

import numpy as np

MAX_BYTES = 10  # a u64 needs at most 10 seven-bit groups
_FILTERS = [{"id": lzma.FILTER_LZMA2, "preset": 6}]  # 9 gains nothing here and is 4x slower
_DICTIONARY = 8 << 20  # preset 6's dictionary, which decoders allocate


def zigzag(values):
    """Signed int64 → unsigned: 0, -1, 1, -2 … ↦ 0, 1, 2, 3 …"""
    values = np.asarray(values, dtype=np.int64)
    return ((values << 1) ^ (values >> 63)).astype(np.uint64)


def unzigzag(values):
    values = np.asarray(values, dtype=np.uint64)
    return ((values >> np.uint64(1)).astype(np.int64)) ^ -((values & np.uint64(1)).astype(np.int64))


def encode(values):
    """Unsigned ints (k,) → LEB128 bytes."""
    v = np.asarray(values, dtype=np.uint64)
    if len(v) == 0:
        return b""
    shifts = np.arange(MAX_BYTES, dtype=np.uint64) * np.uint64(7)
    groups = (v[:, None] >> shifts[None, :]) & np.uint64(0x7F)
    length = np.maximum(1, MAX_BYTES - np.argmax((groups[:, ::-1] != 0), axis=1))
    length[(groups == 0).all(axis=1)] = 1
    used = np.arange(MAX_BYTES)[None, :] < length[:, None]
    more = np.arange(MAX_BYTES)[None, :] < (length - 1)[:, None]
    out = (groups | np.where(more, np.uint64(0x80), np.uint64(0))).astype(np.uint8)
    return out[used].tobytes()


def decode(data, count):
    """LEB128 bytes → exactly ``count`` unsigned ints; raises ValueError when they do not fit.

    Temporaries are ``count``-sized (one pass per byte position), not one int64 per input byte:
    a hostile blob may expand to 10 bytes per value it claims.
    """
    b = np.frombuffer(data, dtype=np.uint8)
    if len(b) == count and (count == 0 or b.max() < 0x80):  # every value one byte: the common case
        return b.astype(np.uint64)
    ends = np.flatnonzero(b < 0x80)
    if len(ends) != count or (count and ends[-1] != len(b) - 1):
        raise ValueError(f"expected {count} varints, found {len(ends)} in {len(b)} bytes")
    starts = np.concatenate([[0], ends[:-1] + 1])
    lengths = ends - starts + 1
    if lengths.max() > MAX_BYTES:
        raise ValueError("a varint is longer than 10 bytes")
    values = (b[starts] & 0x7F).astype(np.uint64)
    for position in range(1, int(lengths.max())):
        longer = np.flatnonzero(lengths > position)
        values[longer] |= (b[starts[longer] + position] & 0x7F).astype(np.uint64) << np.uint64(7 * position)
    return values


def pack(raw, width=None):
    """Raw LZMA2 (no container header, deterministic).

    The dictionary is the smallest power of two that holds ``raw`` (4 KiB … 8 MiB): no match
    reaches further back than the start, and setting up preset 6's 8 MiB one costs more than
    compressing a few kilobytes (3.6 → 0.5 ms for 2 KB). Decoders keep the 8 MiB dictionary.

    ``width`` (1, 2 or 4): ``raw`` is little-endian integers of that many bytes, so a literal's
    statistics follow its place in an integer (``lp = pb = log2 width``) and not the byte
    before (``lc = 0``); None: a byte stream such as varints, where one bit of the byte before
    (``lc = 1``) tells a continuation byte from a first one. LZMA2 writes these settings into
    its chunks, so decoders need only the dictionary. Against preset 6's ``lc = 3, pb = 2``
    on the bench's cow, cactus, bunny and armadillo streams: 1-byte integer blocks 4.3 %,
    2-byte ones 2.4 %, varint blocks 1.3–1.7 % fewer bytes; binary-tree-3 matching finds the
    same matches sooner.
    """
    size = min(max(4096, 1 << (len(raw) - 1).bit_length()), _DICTIONARY)
    if width is None:
        literals = {"lc": 1, "lp": 0, "pb": 0}
    elif width in (1, 2, 4):
        position_bits = width.bit_length() - 1
        literals = {"lc": 0, "lp": position_bits, "pb": position_bits}
    else:
        raise ValueError(f"integers of {width} bytes are not packed")
    options = dict(_FILTERS[0], dict_size=size, mf=lzma.MF_BT3, **literals)
    return lzma.compress(raw, format=lzma.FORMAT_RAW, filters=[options])


def unpack(data, limit):
    """Inverse of :func:`pack`, refusing to produce more than ``limit`` bytes."""
    decompressor = lzma.LZMADecompressor(format=lzma.FORMAT_RAW, filters=_FILTERS)
    try:
        out = decompressor.decompress(data, max_length=limit)
    except lzma.LZMAError as error:
        raise ValueError(f"compressed payload is corrupted ({error})") from None
    if not decompressor.eof and (decompressor.needs_input is False or len(out) >= limit):
        raise ValueError(f"compressed payload expands beyond its {limit}-byte bound")
    return out
