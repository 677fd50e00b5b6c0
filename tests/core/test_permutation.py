import math
from itertools import permutations

import numpy as np
import pytest

from addon.core import permutation


def listed_number(order):
    """The Lehmer number of ``order`` the slow way: a list of the unused values, Horner's rule."""
    unused, number = list(range(len(order))), 0
    for value in order:
        number = number * len(unused) + unused.index(value)
        unused.remove(value)
    return number


def listed_order(number, n):
    """The permutation of ``n`` values numbered ``number`` the slow way."""
    digits = []
    for radix in range(1, n + 1):
        number, digit = divmod(number, radix)
        digits.append(digit)
    unused = list(range(n))
    return [unused.pop(digit) for digit in reversed(digits)]


def test_the_permutations_of_three_values_are_numbered_in_lexicographic_order():
    numbers = [int.from_bytes(permutation.pack(np.array(p)), "little") for p in permutations(range(3))]
    assert numbers == [0, 1, 2, 3, 4, 5]
    assert permutation.pack(np.array([2, 0, 1])) == bytes([4])  # digits 2, 0, 0: (2·2 + 0)·1 + 0


@pytest.mark.parametrize("n", range(1, 7))
def test_every_permutation_of_a_few_values_is_its_lexicographic_rank(n):
    """Odd lengths pad the blocks and the radix tree at some level from n = 3 on."""
    for rank, order in enumerate(permutations(range(n))):
        data = permutation.pack(np.array(order))
        assert int.from_bytes(data, "little") == rank
        assert permutation.unpack(data, n).tolist() == list(order)


def test_random_permutations_and_numbers_match_the_slow_way():
    rng = np.random.default_rng(41)
    for n in [*rng.integers(8, 2000, size=20), 1023, 1024, 1025, 2049]:
        order = rng.permutation(n)
        data = permutation.pack(order)
        assert int.from_bytes(data, "little") == listed_number(order.tolist())
        number = int(rng.integers(2 ** 62)) ** 40 % math.factorial(n)  # any number below n!
        assert permutation.unpack(number.to_bytes(len(data), "little"), n).tolist() == listed_order(number, n)


@pytest.mark.parametrize("n", [0, 1, 2, 7, 100, 5261, permutation.MAX_VALUES])
def test_round_trip_in_the_least_whole_bytes(n):
    order = np.random.default_rng(n).permutation(n)
    data = permutation.pack(order)
    assert len(data) == math.ceil(math.log2(math.factorial(n)) / 8) if n > 1 else len(data) == 0
    np.testing.assert_array_equal(permutation.unpack(data, n), order)


def test_other_bytes_are_refused():
    data = permutation.pack(np.arange(10)[::-1])  # the last permutation: 10! − 1
    assert int.from_bytes(data, "little") == math.factorial(10) - 1
    with pytest.raises(ValueError, match="not below 10!"):
        permutation.unpack((math.factorial(10)).to_bytes(len(data), "little"), 10)
    with pytest.raises(ValueError, match="takes 3 bytes, not 4"):
        permutation.unpack(data + b"\0", 10)
    with pytest.raises(ValueError, match="at most"):
        permutation.unpack(b"", permutation.MAX_VALUES + 1)
    with pytest.raises(ValueError, match="at most"):
        permutation.pack(np.arange(permutation.MAX_VALUES + 1))
