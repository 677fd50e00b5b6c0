"""Canonical Huffman codes over a small alphabet, vectorized both ways.

Encoding places every symbol's code with array arithmetic. Decoding reads the code that would
start at every bit position of the stream from one table, then follows the chain of code
lengths from bit 0 by pointer doubling (``log2(count)`` rounds over the bits), so neither
direction loops over symbols. Codes are at most ``MAX_LENGTH`` bits, so a code table is one
4-bit length per symbol.
"""

import heapq

import numpy as np

MAX_LENGTH = 15


def _huffman(counts):
    """Plain Huffman code lengths (k,) of ``counts`` (k,); ties broken by first symbol, so the
    lengths are the same on every run."""
    lengths = np.zeros(len(counts), dtype=np.int64)
    heap = [(int(c), s, (s,)) for s, c in enumerate(counts) if c > 0]
    if len(heap) == 1:
        lengths[heap[0][1]] = 1
    heapq.heapify(heap)
    while len(heap) > 1:  # at most one step per symbol of the alphabet, not per coded value
        c1, s1, group1 = heapq.heappop(heap)
        c2, s2, group2 = heapq.heappop(heap)
        lengths[list(group1 + group2)] += 1
        heapq.heappush(heap, (c1 + c2, min(s1, s2), group1 + group2))
    return lengths


def code_lengths(counts, max_length=MAX_LENGTH):
    """Huffman code lengths (k,) for symbol ``counts`` (k,), none longer than ``max_length``
    (counts are halved until they fit); 0 for symbols that do not occur."""
    counts = np.asarray(counts, dtype=np.int64)
    while True:
        lengths = _huffman(counts)
        if lengths.max(initial=0) <= max_length:
            return lengths
        counts = np.where(counts > 0, (counts + 1) // 2, 0)  # all ones at worst: a balanced tree


def canonical_codes(lengths):
    """Canonical codes (k,) for code ``lengths`` (k,): shorter codes first, then by symbol.

    Raises ValueError when the lengths break Kraft's inequality (no prefix code has them)."""
    lengths = np.asarray(lengths, dtype=np.int64)
    if (lengths < 0).any() or (lengths > MAX_LENGTH).any():
        raise ValueError(f"Huffman code lengths must be 0 to {MAX_LENGTH}")
    used = lengths > 0
    if np.sum(np.left_shift(1, MAX_LENGTH - lengths[used])) > 1 << MAX_LENGTH:
        raise ValueError("Huffman code lengths describe no prefix code")
    order = np.lexsort((np.arange(len(lengths)), lengths))
    order = order[used[order]]
    codes = np.zeros(len(lengths), dtype=np.int64)
    code, previous = 0, 0
    for symbol in order:  # over the alphabet only
        code <<= int(lengths[symbol]) - previous
        codes[symbol], previous = code, int(lengths[symbol])
        code += 1
    return codes


def encode(symbols, lengths):
    """``symbols`` (n,) coded with ``lengths`` (k,) → (bit count, packed bytes, MSB first)."""
    symbols = np.asarray(symbols, dtype=np.int64)
    lengths = np.asarray(lengths, dtype=np.int64)
    codes = canonical_codes(lengths)
    size, code = lengths[symbols], codes[symbols]
    if (size == 0).any():
        raise ValueError("a symbol to code has no Huffman code")
    starts = np.cumsum(size) - size
    total = int(starts[-1] + size[-1]) if len(symbols) else 0
    bits = np.zeros(total, dtype=np.uint8)
    for j in range(int(size.max(initial=0))):  # one pass per bit of the longest code
        has = size > j
        bits[starts[has] + j] = (code[has] >> (size[has] - 1 - j)) & 1
    return total, np.packbits(bits).tobytes()


def decode(data, bit_count, count, lengths):
    """``count`` symbols (count,) from :func:`encode`'s output; ValueError unless the codes
    fill exactly ``bit_count`` bits of ``data`` (None: they end in its last byte, as a container
    that sends only the byte length implies; format version 14)."""
    lengths = np.asarray(lengths, dtype=np.int64)
    codes = canonical_codes(lengths)
    exact = bit_count is not None
    if not exact:
        bit_count = 8 * len(data)  # codes past the real end run into the zero padding, then the end
    if (len(data) != (bit_count + 7) // 8 or not count <= bit_count <= MAX_LENGTH * count + (0 if exact else 7)
            or bit_count >= 1 << 30):  # positions plus a code length stay within int32
        raise ValueError(f"a Huffman block of {len(data)} bytes cannot hold {count} codes in {bit_count} bits")
    if count == 0:
        return np.zeros(0, dtype=np.int64)
    table_size = np.zeros(1 << MAX_LENGTH, dtype=np.int32)  # code length starting with each 15-bit window
    table_symbol = np.zeros(1 << MAX_LENGTH, dtype=np.int64)
    for symbol in np.flatnonzero(lengths):  # over the alphabet only
        shift = MAX_LENGTH - int(lengths[symbol])
        first = int(codes[symbol]) << shift
        table_size[first:first + (1 << shift)] = lengths[symbol]
        table_symbol[first:first + (1 << shift)] = symbol
    padded = np.zeros(len(data) + 3, dtype=np.int32)
    padded[:len(data)] = np.frombuffer(data, dtype=np.uint8)
    position = np.arange(bit_count, dtype=np.int32)  # int32 throughout: about 30 bytes per bit at the peak
    byte = position >> 3
    window = (((padded[byte] << 16) | (padded[byte + 1] << 8) | padded[byte + 2]) >> (9 - (position & 7))) \
        & ((1 << MAX_LENGTH) - 1)
    del byte
    size = table_size[window]
    # The next code's start after a code at each bit (bit_count: the end; bit_count + 1: no
    # valid code there). Doubling: after round r, jump = next applied 2^r times.
    jump = np.empty(bit_count + 2, dtype=np.int32)
    jump[:bit_count] = np.where(size > 0, np.minimum(position + size, bit_count + 1), bit_count + 1)
    jump[bit_count:] = bit_count + 1
    del position
    starts = np.zeros(1, dtype=np.int32)
    while len(starts) < count:
        starts = np.concatenate([starts, jump[starts]])
        jump = jump[jump]
    starts = starts[:count]
    end = starts[-1] + size[starts[-1]] if starts.max() < bit_count else bit_count + 1
    if (size[starts[starts < bit_count]] == 0).any() or not (
            end == bit_count if exact else bit_count - 8 < end <= bit_count):
        raise ValueError(f"a Huffman block does not hold {count} codes in exactly {bit_count} bits" if exact else
                         f"a Huffman block does not hold {count} codes ending in its last of {len(data)} bytes")
    return table_symbol[window[starts]]


def pack_lengths(lengths):
    """Code lengths (k,) → ⌈k/2⌉ bytes of 4-bit nibbles, two symbols a byte, high nibble first
    (an odd count padded with a 0)."""
    lengths = np.append(np.asarray(lengths, dtype=np.int64), np.zeros(len(lengths) % 2, dtype=np.int64))
    return (lengths[0::2] << 4 | lengths[1::2]).astype(np.uint8).tobytes()


def unpack_lengths(data):
    """Inverse of :func:`pack_lengths`: the ``2 · len(data)`` lengths (the pad included)."""
    table = np.frombuffer(data, dtype=np.uint8).astype(np.int64)
    return np.stack([table >> 4, table & 15], axis=1).ravel()
