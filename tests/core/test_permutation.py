import math
from itertools import permutations

import numpy as np
import pytest

from addon.core import permutation


def test_the_permutations_of_three_values_are_numbered_in_lexicographic_order():
    numbers = [int.from_bytes(permutation.pack(np.array(p)), "little") for p in permutations(range(3))]
    assert numbers == [0, 1, 2, 3, 4, 5]
    assert permutation.pack(np.array([2, 0, 1])) == bytes([4])  # digits 2, 0, 0: (2·2 + 0)·1 + 0


@pytest.mark.parametrize("n", [0, 1, 2, 7, 100, 5261])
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
