"""Canonical Huffman codes: hand-checkable codes, exact round trips, hostile blocks refused."""

import numpy as np
import pytest

from addon.core import huffman


def test_lengths_and_canonical_codes_by_hand():
    lengths = huffman.code_lengths([5, 0, 2, 1, 1])  # symbol 1 never occurs
    np.testing.assert_array_equal(lengths, [1, 0, 2, 3, 3])
    np.testing.assert_array_equal(huffman.canonical_codes(lengths), [0b0, 0, 0b10, 0b110, 0b111])
    bit_count, data = huffman.encode([0, 2, 4, 0], lengths)
    assert bit_count == 7 and data == bytes([0b0101110 << 1])


def test_a_single_symbol_gets_one_bit_per_value():
    lengths = huffman.code_lengths([0, 9])
    np.testing.assert_array_equal(lengths, [0, 1])
    bit_count, data = huffman.encode([1] * 9, lengths)
    assert bit_count == 9
    np.testing.assert_array_equal(huffman.decode(data, bit_count, 9, lengths), [1] * 9)


def test_lengths_stay_within_the_limit_on_fibonacci_counts():
    counts = [1, 1]
    while len(counts) < 28:
        counts.append(counts[-1] + counts[-2])
    assert huffman._huffman(np.array(counts)).max() == 27
    lengths = huffman.code_lengths(counts)
    assert lengths.max() <= huffman.MAX_LENGTH
    assert np.sum(2.0 ** -lengths) <= 1.0


@pytest.mark.parametrize("seed", range(3))
def test_round_trip_is_exact_and_near_the_entropy(seed):
    rng = np.random.default_rng(seed)
    p = rng.dirichlet(np.full(28, 0.3))
    symbols = rng.choice(28, size=20_000, p=p)
    counts = np.bincount(symbols, minlength=28)
    lengths = huffman.code_lengths(counts)
    bit_count, data = huffman.encode(symbols, lengths)
    np.testing.assert_array_equal(huffman.decode(data, bit_count, len(symbols), lengths), symbols)
    np.testing.assert_array_equal(huffman.decode(data, None, len(symbols), lengths), symbols)  # ends implied
    share = counts[counts > 0] / len(symbols)
    entropy = -np.sum(counts[counts > 0] * np.log2(share))
    assert entropy <= bit_count < entropy + len(symbols)  # Huffman: less than one bit over per value


def test_lengths_breaking_krafts_inequality_are_refused():
    with pytest.raises(ValueError, match="no prefix code"):
        huffman.canonical_codes([1, 1, 1])
    with pytest.raises(ValueError, match="0 to 15"):
        huffman.canonical_codes([16, 1])


def test_blocks_that_do_not_fill_their_bits_exactly_are_refused():
    lengths = np.array([1, 2, 2])
    bit_count, data = huffman.encode([0, 1, 2, 0], lengths)  # 0 10 11 0: 6 bits
    with pytest.raises(ValueError):
        huffman.decode(data, bit_count, 5, lengths)  # one code too many
    with pytest.raises(ValueError):
        huffman.decode(data, bit_count - 1, 4, lengths)  # the last code cut
    with pytest.raises(ValueError):
        huffman.decode(data + b"\0", bit_count, 4, lengths)  # a trailing byte
    incomplete = np.array([2, 2, 0])  # codes 00 and 01: a block starting 1… holds no code
    with pytest.raises(ValueError):
        huffman.decode(bytes([0b10000000]), 2, 1, incomplete)


def test_blocks_whose_codes_do_not_end_in_their_last_byte_are_refused():
    """Without a bit count (format version 14) the codes must end in the block's last byte."""
    lengths = np.array([1, 2, 2])
    _, data = huffman.encode([0, 1, 2, 0], lengths)  # 0 10 11 0: 6 bits, then 2 of padding
    assert huffman.decode(data, None, 4, lengths).tolist() == [0, 1, 2, 0]
    assert huffman.decode(data, None, 3, lengths).tolist() == [0, 1, 2]  # the count says where the codes end
    assert huffman.decode(data, None, 6, lengths).tolist() == [0, 1, 2, 0, 0, 0]  # …and reads padding as codes
    with pytest.raises(ValueError, match="last of 1 bytes"):
        huffman.decode(data, None, 7, lengths)  # past the padding
    with pytest.raises(ValueError, match="last of 2 bytes"):
        huffman.decode(data + b"\0", None, 4, lengths)  # a trailing byte
    assert len(huffman.decode(b"", None, 0, lengths)) == 0
    with pytest.raises(ValueError):
        huffman.decode(b"\0", None, 0, lengths)


def test_code_lengths_pack_as_nibbles_two_a_byte():
    assert huffman.pack_lengths([1, 15, 3]) == bytes([0x1F, 0x30])  # an odd count padded with a 0
    np.testing.assert_array_equal(huffman.unpack_lengths(bytes([0x1F, 0x30])), [1, 15, 3, 0])
