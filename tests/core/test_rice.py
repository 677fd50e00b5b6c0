"""Rice codes: exact round trips, the chosen parameter, and hostile bytes."""

import numpy as np
import pytest

from addon.core import rice


@pytest.mark.parametrize("compact", [True, False])  # False: the u32 unary bit count before version 14
@pytest.mark.parametrize("scale", [0.3, 3.0, 300.0])
def test_round_trip_of_geometric_values(scale, compact):
    u = np.random.default_rng(0).geometric(1 / (1 + scale), size=5000).astype(np.uint64) - np.uint64(1)
    k, bits = rice.best_k(u)
    data = rice.encode(u, k, compact)
    np.testing.assert_array_equal(rice.decode(data, len(u), compact), u)
    assert len(data) == (1 if compact else 5) + (bits - len(u) * k + 7) // 8 + (len(u) * k + 7) // 8


@pytest.mark.parametrize("seed", range(6))
def test_best_k_is_the_exhaustive_minimum(seed):
    rng = np.random.default_rng(seed)
    u = np.concatenate([rng.geometric(1 / (1 + 10.0 ** rng.uniform(-1, 4)), size=int(rng.integers(1, 3000))) - 1,
                        rng.integers(0, 2 ** int(rng.integers(1, 20)), size=int(rng.integers(0, 50)))]).astype(np.uint64)
    costs = [int(np.sum(u >> np.uint64(k))) + len(u) * (1 + k) for k in range(rice.MAX_K + 1)]
    assert rice.best_k(u) == (int(np.argmin(costs)), min(costs))


def test_hand_checked_bits():
    # k = 1: 0 → "1"|"0", 3 → "01"|"1", 2 → "01"|"0": unary 1 01 01 = 10101, remainders 010
    data = rice.encode(np.array([0, 3, 2], dtype=np.uint64), 1)
    assert data == bytes([1, 0b10101000, 0b01000000])
    assert rice.encode(np.array([0, 3, 2], dtype=np.uint64), 1, compact=False) == bytes([1, 5, 0, 0, 0]) + data[1:]
    assert rice.best_k(np.zeros(10, dtype=np.uint64)) == (0, 10)


@pytest.mark.parametrize("compact", [True, False])
def test_empty_and_bad_streams(compact):
    assert len(rice.decode(rice.encode(np.zeros(0, dtype=np.uint64), 2, compact), 0, compact)) == 0
    data = rice.encode(np.arange(20, dtype=np.uint64), 2, compact)
    for count in (19, 21, 0):
        with pytest.raises(ValueError):
            rice.decode(data, count, compact)
    with pytest.raises(ValueError):
        rice.decode(data[:-1], 20, compact)
    with pytest.raises(ValueError):
        rice.decode(data + b"\0", 20, compact)  # a byte more than the code
    with pytest.raises(ValueError):
        rice.decode(b"\x11" + data[1:], 20, compact)  # k beyond the limit
    with pytest.raises(ValueError, match="too short"):
        rice.decode(b"", 0, compact)
    rng = np.random.default_rng(1)
    for _ in range(200):
        mutated = bytearray(data)
        mutated[rng.integers(0, len(data))] ^= 1 << int(rng.integers(0, 8))
        try:
            assert len(rice.decode(bytes(mutated), 20, compact)) == 20
        except ValueError:
            pass


def test_codes_with_a_k_per_value_round_trip_and_match_one_k_where_all_are_equal():
    rng = np.random.default_rng(2)
    ks = rng.integers(0, rice.MAX_K + 1, 3000)
    u = (rng.geometric(0.4, 3000).astype(np.uint64) - np.uint64(1)) << ks.astype(np.uint64)
    u |= rng.integers(0, 2 ** 16, 3000).astype(np.uint64) & ((np.uint64(1) << ks.astype(np.uint64)) - np.uint64(1))
    np.testing.assert_array_equal(rice.decode_widths(rice.encode_widths(u, ks), ks), u)
    same = np.full(3000, 3)
    assert rice.encode_widths(u, same) == rice.encode(u, 3)[1:]  # the same streams, less the k byte
    # k = 0, 2, 1: 1 → "01"|"", 6 → "01"|"10", 0 → "1"|"0": unary 01011 and remainders 100
    assert rice.encode_widths(np.array([1, 6, 0], dtype=np.uint64), [0, 2, 1]) == bytes([0b01011000, 0b10000000])
    assert len(rice.decode_widths(b"", np.zeros(0, dtype=np.int64))) == 0


def test_codes_with_a_k_per_value_refuse_bytes_that_do_not_fit_them():
    ks = np.array([0, 2, 1, 5])
    data = rice.encode_widths(np.array([1, 6, 0, 40], dtype=np.uint64), ks)
    for wrong in (ks[:3], np.r_[ks, 0], ks + 4):
        with pytest.raises(ValueError):
            rice.decode_widths(data, wrong)
    with pytest.raises(ValueError):
        rice.decode_widths(data[:-1], ks)
    with pytest.raises(ValueError):
        rice.decode_widths(data + b"\0", ks)
