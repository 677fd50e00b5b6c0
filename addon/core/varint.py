"""Vectorized LEB128 varints and zigzag signs, plus raw-LZMA packing, for stream payloads."""

import lzma

import numpy as np

MAX_BYTES = 10  # a u64 needs at most 10 seven-bit groups
_FILTERS = [{"id": lzma.FILTER_LZMA2, "preset": 6}]  # 9 gains nothing here and is 4x slower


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
    """LEB128 bytes → exactly ``count`` unsigned ints; raises ValueError when they do not fit."""
    b = np.frombuffer(data, dtype=np.uint8)
    ends = np.flatnonzero(b < 0x80)
    if len(ends) != count or (count and ends[-1] != len(b) - 1):
        raise ValueError(f"expected {count} varints, found {len(ends)} in {len(b)} bytes")
    if count == 0:
        return np.zeros(0, dtype=np.uint64)
    starts = np.concatenate([[0], ends[:-1] + 1])
    if np.any(ends - starts >= MAX_BYTES):
        raise ValueError("a varint is longer than 10 bytes")
    group = np.repeat(np.arange(count), ends - starts + 1)
    position = np.arange(len(b)) - starts[group]
    parts = (b & 0x7F).astype(np.uint64) << (position.astype(np.uint64) * np.uint64(7))
    return np.add.reduceat(parts, starts)


def pack(raw):
    """Raw LZMA2 (no container header, deterministic)."""
    return lzma.compress(raw, format=lzma.FORMAT_RAW, filters=_FILTERS)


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
