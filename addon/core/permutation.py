"""A permutation of ``n`` values in ⌈log₂ n! / 8⌉ bytes: its Lehmer code as one integer.

A mesh whose file order is random (the cactus) sends the order its connectivity walk visits
the vertices in as a permutation with no structure to exploit; index differences packed with
LZMA take 8.0 KB for the cactus's 5,261 vertices, the least any coder needs is 7.2 KB
(log₂ 5261! bits). The Lehmer code gets there: digit ``d_i`` is the rank of the order's ``i``-th value
among the values not yet used, in ``[0, n − i)``, and the digits are one mixed-radix integer
``N = ((d₀·(n − 1) + d₁)·(n − 2) + d₂)…`` below ``n!``.

Both directions are array operations over ⌈log₂ n⌉ levels of blocks of indices, each level
merging pairs of blocks by one sort and a binary search, and the integer is built and split
along a product tree of the radices, so that its big-integer products and divisions are of
balanced operands (16,384 values: 31 ms to pack, 59 ms to unpack, most of it CPython's long
division; the Python loops over a Fenwick tree and one radix at a time they replace took 0.13
and 0.33 s). The format keeps the bound ``MAX_VALUES`` that those loops set.
"""

import numpy as np

MAX_VALUES = 1 << 14
_divmod = np.frompyfunc(divmod, 2, 2)


def pack(order):
    """The bytes (little-endian) of the Lehmer number of ``order``, a permutation of ``range(n)``."""
    n = len(order)
    if n > MAX_VALUES:
        raise ValueError(f"permutations of at most {MAX_VALUES} values are coded as a Lehmer number, not {n}")
    tree = _radix_tree(n)
    values = _digits(np.asarray(order, dtype=np.int64)).astype(object)
    for radices in tree[:-1]:  # merge pairs upwards: (high, low) → high · (low's radices' product) + low
        values = np.append(values, [0] * (len(radices) - len(values)))
        values = values[0::2] * radices[1::2] + values[1::2]
    return int(values[0] if n else 0).to_bytes(_length(tree[-1][0]), "little")


def unpack(data, n):
    """The permutation (n,) int64 whose :func:`pack` is ``data``; ValueError for any other bytes."""
    if not 0 <= n <= MAX_VALUES:
        raise ValueError(f"a Lehmer-coded permutation has at most {MAX_VALUES} values, not {n}")
    tree = _radix_tree(n)
    count = tree[-1][0]  # n!
    if len(data) != _length(count):
        raise ValueError(f"a permutation of {n} values takes {_length(count)} bytes, not {len(data)}")
    number = int.from_bytes(data, "little")
    if number >= count:
        raise ValueError(f"the number is not below {n}!, so it is no permutation of {n} values")
    values = np.array([number], dtype=object)
    for radices in tree[-2::-1]:  # split pairs downwards: value → divmod(value, low's radices' product)
        high, low = _divmod(values[:len(radices) // 2], radices[1::2])  # a padded pair has no halves
        values = np.empty(len(radices), dtype=object)
        values[0::2], values[1::2] = high, low
    return _order(values[:n].astype(np.int64))


def _length(count):
    """Bytes of a number below ``count``."""
    return ((count - 1).bit_length() + 7) // 8


def _radix_tree(n):
    """Products of the radices ``n − i`` over aligned blocks of 1, 2, 4 … digits, as object arrays.

    Level 0 holds the radices, each later one the products of pairs of the one before; a level
    of odd length is padded with radix 1 (a digit that is always 0). The last level is ``[n!]``.
    """
    level = np.arange(n, 0, -1).astype(object) if n else np.array([1], dtype=object)
    tree = [level]
    while len(level) > 1:
        if len(level) % 2:
            level = tree[-1] = np.append(level, 1)
        level = level[0::2] * level[1::2]
        tree.append(level)
    return tree


def _blocks(n, width):
    """Per index (n,): its pair of blocks of ``width`` indices, and whether it is in the pair's first block."""
    index = np.arange(n)
    return index // (2 * width), (index // width) % 2 == 0


def _digits(order):
    """Lehmer digits (n,) of ``order``: ``d_i`` = how many later values are smaller than ``order[i]``.

    Summed over the levels: each index counts the smaller values in the second block of its pair.
    """
    n = len(order)
    digits = np.zeros(n, dtype=np.int64)
    width = 1
    while width < n:
        pair, first = _blocks(n, width)
        later = np.sort(pair[~first] * n + order[~first])  # the second blocks' values, pair by pair
        keys = pair[first] * n
        digits[first] += np.searchsorted(later, keys + order[first]) - np.searchsorted(later, keys)
        width *= 2
    return digits


def _order(digits):
    """The permutation (n,) whose Lehmer digits are ``digits`` (each ``d_i < n − i``).

    Sorting the values as they come from the last index to the first inserts ``order[i]`` at place
    ``d_i`` among the later values. For a block ``[a, b)`` of indices, ``place`` holds each index's
    place among the block's values and the ``n − b`` later ones (known only by their count).
    Merging a pair of blocks, the first block's places are already final, and the second's place
    ``k`` becomes the ``k``-th place the first block left free. At the end places are values.
    """
    n = len(digits)
    place = digits.copy()
    width = 1
    while width < n:
        pair, first = _blocks(n, width)
        taken = np.sort(pair[first] * n + place[first])  # the first blocks' places, pair by pair
        start = np.searchsorted(taken, taken // n * n)  # each taken place's pair start in ``taken``
        free_before = taken - np.arange(len(taken)) + start  # key of: free places before it, in its pair
        keys = pair[~first] * n
        place[~first] += np.searchsorted(free_before, keys + place[~first], side="right") - np.searchsorted(
            free_before, keys)
        width *= 2
    return place
