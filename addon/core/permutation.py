"""A permutation of ``n`` values in ⌈log₂ n! / 8⌉ bytes: its Lehmer code as one integer.

A mesh whose file order is random (the cactus) sends the order its connectivity walk visits
the vertices in as a permutation with no structure to exploit; index differences packed with
LZMA take 8.0 KB for the cactus's 5,261 vertices, the least any coder needs is 7.2 KB
(log₂ 5261! bits). The Lehmer code gets there: digit ``d_i`` is the rank of the order's ``i``-th value
among the values not yet used, in ``[0, n − i)``, and the digits are one mixed-radix integer
``N = ((d₀·(n − 1) + d₁)·(n − 2) + d₂)…`` below ``n!``. Both directions are Python loops over
the values (a Fenwick tree of the unused ones) and big-integer arithmetic quadratic in ``n``,
so only permutations of at most ``MAX_VALUES`` are coded this way (5,261: 33 ms to decode;
16,384: 0.3 s).
"""

import math

import numpy as np

MAX_VALUES = 1 << 14


def pack(order):
    """The bytes (little-endian) of the Lehmer number of ``order``, a permutation of ``range(n)``."""
    n = len(order)
    if n > MAX_VALUES:
        raise ValueError(f"permutations of at most {MAX_VALUES} values are coded as a Lehmer number, not {n}")
    unused = _Unused(n)
    number = 0
    for i, value in enumerate(order.tolist()):
        number = number * (n - i) + unused.rank_and_remove(value)
    return number.to_bytes(_length(math.factorial(n)), "little")


def unpack(data, n):
    """The permutation (n,) int64 whose :func:`pack` is ``data``; ValueError for any other bytes."""
    if not 0 <= n <= MAX_VALUES:
        raise ValueError(f"a Lehmer-coded permutation has at most {MAX_VALUES} values, not {n}")
    count = math.factorial(n)
    if len(data) != _length(count):
        raise ValueError(f"a permutation of {n} values takes {_length(count)} bytes, not {len(data)}")
    number = int.from_bytes(data, "little")
    if number >= count:
        raise ValueError(f"the number is not below {n}!, so it is no permutation of {n} values")
    digits = [0] * n
    for i in range(n - 1, -1, -1):
        number, digits[i] = divmod(number, n - i)
    unused = _Unused(n)
    return np.array([unused.remove_at_rank(d) for d in digits], dtype=np.int64)


def _length(count):
    """Bytes of a number below ``count``."""
    return ((count - 1).bit_length() + 7) // 8


class _Unused:
    """The values ``range(n)`` not yet removed, as a Fenwick tree of 0/1 counts."""

    def __init__(self, n):
        self.n = n
        self.tree = [i & -i for i in range(n + 1)]  # every value present: node i counts lowbit(i) of them

    def _remove(self, value):
        i, tree = value + 1, self.tree
        while i <= self.n:
            tree[i] -= 1
            i += i & -i

    def rank_and_remove(self, value):
        """How many unused values are below ``value``; then ``value`` is used."""
        rank, i, tree = 0, value, self.tree
        while i > 0:
            rank += tree[i]
            i -= i & -i
        self._remove(value)
        return rank

    def remove_at_rank(self, rank):
        """The unused value with ``rank`` unused values below it, now used."""
        position, tree = 0, self.tree
        for bit in range(self.n.bit_length(), -1, -1):
            step = position + (1 << bit)
            if step <= self.n and tree[step] <= rank:
                position = step
                rank -= tree[step]
        self._remove(position)
        return position
