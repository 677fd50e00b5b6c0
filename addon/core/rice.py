"""Vectorized Rice codes for small unsigned integers, with the unary and remainder parts in
separate bit streams so both directions run without a loop over symbols.

A value ``u`` with parameter ``k`` is ``u >> k`` zeros then a one in the unary stream, and
its low ``k`` bits (most significant first) in the remainder stream. Near-optimal for
geometric-like distributions such as quantized prediction residuals.
"""

import struct

import numpy as np

MAX_K = 16


def best_k(u):
    """The ``k`` in 0..MAX_K that codes ``u`` (uint) in the fewest bits, and that bit count."""
    u = np.asarray(u, dtype=np.uint64)
    # Σ (u >> k) falls by Σ ceil((u >> k) / 2) per step, which never grows with k: the cost is
    # convex in k, so the first k that the next one does not beat is the best.
    best = 0, int(np.sum(u)) + len(u)
    for k in range(1, MAX_K + 1):
        cost = int(np.sum(u >> np.uint64(k))) + len(u) * (1 + k)
        if cost >= best[1]:
            break
        best = k, cost
    return best


def encode(u, k, compact=True):
    """``u`` (n,) unsigned → ``u8 k`` (then ``u32 unary bits`` unless ``compact``) + packed unary
    stream + packed remainders. A compact code's length, which its container sends, implies
    the unary bit count (format version 14)."""
    unary, remainder = _streams(u, k)
    head = struct.pack("<B", k) if compact else struct.pack("<BI", k, len(unary))
    return head + np.packbits(unary).tobytes() + np.packbits(remainder).tobytes()


def encode_widths(u, ks):
    """``u`` (n,) unsigned, each with its own ``k`` in ``ks`` (n,) → the packed unary stream and
    packed remainders of a compact code, without a head: its container sends the ks."""
    unary, remainder = _streams(u, np.asarray(ks, dtype=np.int64))
    return np.packbits(unary).tobytes() + np.packbits(remainder).tobytes()


def decode(data, count, compact=True):
    """Exactly ``count`` values from :func:`encode`'s bytes; ValueError when they do not fit."""
    head = 1 if compact else 5
    if len(data) < head:
        raise ValueError("Rice stream is too short")
    k = data[0]
    if k > MAX_K:
        raise ValueError(f"Rice stream of {len(data)} bytes does not hold {count} values with k = {k}")
    if compact:
        return _decode(data, head, count, k, count * k, f"with k = {k}")
    (bits,) = struct.unpack_from("<I", data, 1)
    unary_bytes = (bits + 7) // 8
    if len(data) != head + unary_bytes + (count * k + 7) // 8:
        raise ValueError(f"Rice stream of {len(data)} bytes does not hold {count} values with k = {k}")
    unary = np.unpackbits(np.frombuffer(data, dtype=np.uint8, count=unary_bytes, offset=head))[:bits]
    return _values(unary, np.frombuffer(data, dtype=np.uint8, offset=head + unary_bytes), count, k)


def decode_widths(data, ks):
    """Inverse of :func:`encode_widths` for ``ks`` (n,) (each ≤ MAX_K); ValueError when the
    values do not fit ``data``."""
    ks = np.asarray(ks, dtype=np.int64)
    return _decode(data, 0, len(ks), ks, int(ks.sum()), "with their ks")


def _streams(u, k):
    """The unary bits and the remainder bits (MSB first) of ``u`` (n,) with ``k`` (int or (n,))."""
    u = np.asarray(u, dtype=np.uint64)
    quotient = (u >> np.asarray(k, dtype=np.uint64)).astype(np.int64)
    ends = np.cumsum(quotient + 1) - 1
    unary = np.zeros(int(ends[-1]) + 1 if len(u) else 0, dtype=np.uint8)
    unary[ends] = 1
    if np.ndim(k) == 0:
        shifts = np.arange(k - 1, -1, -1, dtype=np.uint64)
        return unary, ((u[:, None] >> shifts[None, :]) & np.uint64(1)).astype(np.uint8).ravel()
    owner, shift = _bit_places(k)
    return unary, ((u[owner] >> shift) & np.uint64(1)).astype(np.uint8)


def _bit_places(ks):
    """For remainders of widths ``ks`` (n,) laid end to end: each bit's value index and shift."""
    owner = np.repeat(np.arange(len(ks)), ks)
    starts = np.cumsum(ks) - ks
    return owner, (ks[owner] - 1 - (np.arange(len(owner)) - starts[owner])).astype(np.uint64)


def _decode(data, head, count, k, remainder_bits, what):
    """``count`` values from a compact code in ``data`` after ``head`` bytes (unary stream, then
    remainders of ``remainder_bits`` bits in all, with ``k`` an int or (count,)); the unary
    stream is what the remainders leave, up to its last one."""
    remainder_bytes = (remainder_bits + 7) // 8
    unary_bytes = len(data) - head - remainder_bytes
    unary = np.unpackbits(np.frombuffer(data, dtype=np.uint8, count=max(unary_bytes, 0), offset=head))
    ones = np.flatnonzero(unary)
    bits = int(ones[-1]) + 1 if len(ones) else 0
    if unary_bytes < 0 or unary_bytes != (bits + 7) // 8:
        raise ValueError(f"Rice stream of {len(data)} bytes does not hold {count} values {what}")
    return _values(unary[:bits], np.frombuffer(data, dtype=np.uint8, offset=head + unary_bytes), count, k)


def _values(unary, remainders, count, k):
    ends = np.flatnonzero(unary)
    if len(ends) != count or (count and ends[-1] != len(unary) - 1):
        raise ValueError(f"Rice stream holds {len(ends)} values, expected {count}")
    quotient = np.diff(ends, prepend=-1) - 1
    bits = np.unpackbits(remainders).astype(np.uint64)
    if np.ndim(k) == 0:
        low = bits[:count * k].reshape(count, k) << np.arange(k - 1, -1, -1, dtype=np.uint64)
        return (quotient.astype(np.uint64) << np.uint64(k)) | low.sum(axis=1, dtype=np.uint64)
    owner, shift = _bit_places(k)
    low = np.bincount(owner, weights=bits[:len(owner)] << shift, minlength=count).astype(np.uint64)  # < 2¹⁶: exact
    return (quotient.astype(np.uint64) << k.astype(np.uint64)) | low
