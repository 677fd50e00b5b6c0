"""Integer blocks (``core/int_blocks.py``): each coding round-trips, wins where it should, and
refuses hostile bytes with an OwvError."""

import struct

import numpy as np
import pytest

from addon.core import huffman, int_blocks, rice, varint
from addon.core import sequence_codec as sc
from addon.core.owv_stream import OwvError, Reader


@pytest.mark.parametrize("values, kind", [
    (np.random.default_rng(5).laplace(0, 1.5, 4000).round(), int_blocks.RICE),  # noise-like residuals
    (np.zeros(4000), 1),  # runs: LZMA wins
    (np.repeat([3, -700, 12], 500), 2),
    (np.random.default_rng(5).laplace(0, 0.4, 4002).round(), 0x20),  # mostly −1, 0, 1: whole triples
    (np.r_[np.random.default_rng(6).laplace(0, 0.4, 2997).round(), [40, -300, 2]], 0x20),  # escapes
])
def test_integer_blocks_pick_the_smaller_coder_and_round_trip(values, kind):
    block = int_blocks.pack_ints(values.astype(np.int64))
    assert block[0] == kind
    np.testing.assert_array_equal(int_blocks.unpack_ints(Reader(block, "test"), len(values)), values)


def _huffman_parts(block):
    """A version 14 Huffman block's code-length table, escaped triples' block and codes."""
    r = Reader(block, "test")
    r.take(1)  # its kind
    body = r.take(r.varint())
    escapes = Reader(body[14:], "test").block()
    return body[:14], escapes, body[14 + len(escapes):]


def _v13_rice_block(values):
    """A version 13 Rice block: kind, u32 length, k and the u32 unary bit count, the codes."""
    zigzagged = varint.zigzag(values)
    coded = rice.encode(zigzagged, rice.best_k(zigzagged)[0], compact=False)
    return bytes([int_blocks.RICE]) + struct.pack("<I", len(coded)) + coded


def _v13_huffman_block(block, triples):
    """The version 13 layout of a version 14 Huffman block of ``triples`` triples: the codes'
    u32 bit count, the codes, then the escaped triples' block."""
    table, escapes, codes = _huffman_parts(block)
    nibbles = np.frombuffer(table, dtype=np.uint8).astype(np.int64)
    lengths = np.stack([nibbles >> 4, nibbles & 15], axis=1).ravel()
    symbols = huffman.decode(codes, None, triples, lengths)
    escaped = int_blocks.unpack_ints(Reader(escapes, "test"), 3 * int((symbols == int_blocks.ESCAPE).sum()))
    body = table + struct.pack("<I", int(lengths[symbols].sum())) + codes + _v13_rice_block(escaped)
    return bytes([int_blocks.TRIPLES]) + struct.pack("<I", len(body)) + body


def huffman_values():
    values = np.random.default_rng(7).laplace(0, 0.4, 3000).round().astype(np.int64)
    values[:3] = [9, 0, 0]  # one escaped triple
    return values


def test_hostile_huffman_blocks_are_refused():
    block = int_blocks.pack_ints(huffman_values())
    assert block[0] == int_blocks.TRIPLES
    table, escapes, codes = _huffman_parts(block)
    assert int_blocks.block(int_blocks.TRIPLES, table + escapes + codes) == block
    with pytest.raises(OwvError, match="triples for 2999"):
        int_blocks.unpack_ints(Reader(block, "test"), 2999)
    for count in (2700, 3300):  # codes ending bytes early or late (not bits: the count is the header's)
        with pytest.raises(OwvError, match="Huffman block does not hold"):
            int_blocks.unpack_ints(Reader(block, "test"), count)
    for bad, message in [
            (table + escapes + codes[:-1], "Huffman block does not hold"),  # the last code cut
            (table + escapes + codes + b"\0", "ending in its last"),  # a byte after the codes
            (table + escapes[:1] + varint.encode([10 ** 6]) + escapes[2:] + codes, "too short"),  # escapes past the end
            (table + escapes[:1] + b"\x80\x00" + escapes[2:] + codes, "needless zero byte"),  # a length of 2 bytes for 0
            (table + int_blocks.block(int_blocks.TRIPLES, int_blocks.pack_huffman(np.array([9, 0, 0]))) + codes, "unknown kind 32")]:  # nested
        with pytest.raises(OwvError, match=message):
            int_blocks.unpack_ints(Reader(int_blocks.block(int_blocks.TRIPLES, bad), "test"), 3000)


def test_version_13_huffman_blocks_still_decode_and_are_refused_when_they_lie():
    values = huffman_values()
    old = _v13_huffman_block(int_blocks.pack_ints(values), 1000)
    np.testing.assert_array_equal(int_blocks.unpack_ints(Reader(old, "test"), 3000, 13), values)
    with pytest.raises(OwvError):
        int_blocks.unpack_ints(Reader(old, "test"), 3000, 14)
    lying = bytearray(old)
    lying[19:23] = (2 ** 32 - 1).to_bytes(4, "little")  # after kind, length and table: a bit count far past the block
    with pytest.raises(OwvError, match="too short"):
        int_blocks.unpack_ints(Reader(bytes(lying), "test"), 3000, 13)


def sparse_triples(count, share, seed):
    """``count`` triples (3 count,), each nonzero with probability ``share``: −1…1 mostly, a few escapes."""
    rng = np.random.default_rng(seed)
    t = np.zeros((count, 3), dtype=np.int64)
    rows = rng.random(count) < share
    t[rows] = rng.laplace(0, 0.6, (rows.sum(), 3)).round()
    t[rows, rng.integers(0, 3, rows.sum())] = rng.choice([-1, 1, 3], rows.sum())
    return t.ravel()


@pytest.mark.parametrize("values", [
    sparse_triples(3000, 0.15, 8),
    np.r_[np.zeros(2997, dtype=np.int64), [0, 1, 0]],  # one triple, at the very end
    np.r_[[0, 0, -1], np.zeros(2997, dtype=np.int64)],  # at the very start
])
def test_mostly_zero_triples_pack_as_runs_and_round_trip(values):
    block = int_blocks.pack_ints(values)
    assert block[0] == int_blocks.RUNS
    np.testing.assert_array_equal(int_blocks.unpack_ints(Reader(block, "test"), len(values)), values)


def test_runs_cost_less_than_whole_triples_on_sparse_triples():
    values = sparse_triples(3000, 0.15, 9)
    triples = int_blocks.pack_ints(values, int_blocks.PLAIN_KINDS | {int_blocks.TRIPLES})
    assert triples[0] == int_blocks.TRIPLES and len(int_blocks.pack_ints(values)) < 0.85 * len(triples)


def test_runs_are_tried_only_on_mostly_zero_triples_and_without_lzma_inside():
    assert int_blocks.pack_runs(sparse_triples(3000, 0.6, 11)) is None  # most triples nonzero: Huffman's
    r = Reader(int_blocks.pack_runs(sparse_triples(3000, 0.15, 11)), "test")
    r.varint()
    assert r.block()[0] in (int_blocks.RICE, int_blocks.TRIPLES)  # the nonzero triples' block


def test_runs_are_refused_before_version_13():
    block = int_blocks.pack_ints(sparse_triples(3000, 0.15, 10))
    assert int_blocks.unpack_ints(Reader(block, "test"), 9000) is not None
    with pytest.raises(OwvError, match="unknown kind 33"):
        int_blocks.unpack_ints(Reader(block, "test"), 9000, 12)


def _runs_block(kept, runs, triples, version):
    """A runs block of format ``version`` (13 or 14), by hand: its nonzero-triple count, the
    Rice-coded runs and the triples' block."""
    runs = np.asarray(runs, dtype=np.uint64)
    triples = np.asarray(triples, dtype=np.int64)
    if version == 13:
        coded = rice.encode(runs, rice.best_k(runs)[0], compact=False)
        body = struct.pack("<II", kept, len(coded)) + coded + _v13_rice_block(triples)
        return bytes([int_blocks.RUNS]) + struct.pack("<I", len(body)) + body
    return int_blocks.block(int_blocks.RUNS, varint.encode([kept]) + int_blocks.pack_ints(triples) + rice.encode(runs, rice.best_k(runs)[0]))


@pytest.mark.parametrize("version", [13, 14])
def test_hand_built_run_blocks_decode(version):
    block = _runs_block(2, [1, 0], [0, 1, 0, 0, 0, -2], version)
    np.testing.assert_array_equal(int_blocks.unpack_ints(Reader(block, "test"), 9, version), [0, 0, 0, 0, 1, 0, 0, 0, -2])


@pytest.mark.parametrize("version", [13, 14])
@pytest.mark.parametrize("kept, runs, triples, count, message", [
    (2, [0, 1], [1, 0, 0, 0, 0, 1], 6, "runs past its 2 triples"),  # the second ends at triple 3
    (1, [2 ** 20], [1, 0, 0], 3000, "run past its 1000 triples"),
    (3, [0, 0], [1, 0, 0] * 3, 30, "Rice stream"),  # fewer runs than it says
    (5, [0] * 5, [1, 0, 0] * 5, 12, "5 runs for 4 triples"),
    (1, [0], [1, 0, 0, 2, 0, 0], 30, "trailing|after a block of runs|hold"),  # too many triples
    (1, [0], [1, 0, 0], 31, "runs for 31 values"),
])
def test_hostile_run_blocks_are_refused(kept, runs, triples, count, message, version):
    with pytest.raises(OwvError, match=message):
        int_blocks.unpack_ints(Reader(_runs_block(kept, runs, triples, version), "test"), count, version)


def _learned_from(*layers):
    codes = int_blocks.LearnedCodes()
    for values in layers:
        codes.add(values)
    return codes


def test_learned_codes_count_runs_and_nonzero_triples():
    values = np.r_[[0, 0, 0] * 2, [1, 0, 0], [0, 0, 0] * 30, [0, -1, 5], [0, 0, 0]]
    codes = _learned_from(values)
    assert codes.runs[2] == 1 and codes.runs[int_blocks.LEARNED_RUN_CAP] == 1 and codes.runs.sum() == 2  # 30: an escape
    assert codes.triples[2 * 9 + 1 * 3 + 1] == 1 and codes.triples[int_blocks.ESCAPE] == 1 and codes.triples.sum() == 2
    run_lengths, triple_lengths = codes.lengths()
    assert (run_lengths > 0).all() and (triple_lengths > 0).all()  # every symbol keeps a code
    assert triple_lengths[int_blocks.ESCAPE] < triple_lengths[0]


@pytest.mark.parametrize("values", [
    sparse_triples(3000, 0.15, 12),
    np.r_[np.zeros(300, dtype=np.int64), [0, 7, 0], np.zeros(600, dtype=np.int64), [-1, 0, 0]],  # a run escape
    np.zeros(900, dtype=np.int64),  # nothing to send
])
def test_runs_in_learned_codes_round_trip(values):
    codes = _learned_from(sparse_triples(3000, 0.15, 13), sparse_triples(3000, 0.15, 14))
    block = int_blocks.block(int_blocks.LEARNED_RUNS, int_blocks.pack_learned(values, codes))
    np.testing.assert_array_equal(int_blocks.unpack_ints(Reader(block, "test"), len(values), learned=codes), values)
    with pytest.raises(OwvError, match="unknown kind 34"):  # where no codes were learned
        int_blocks.unpack_ints(Reader(block, "test"), len(values))


def clustered_triples(count, seed):
    """``count`` nonzero triples (3m,) of a few patterns, most within 2 of the one before and
    some far from it, as real vertex residuals are (runs neither geometric nor rare)."""
    rng = np.random.default_rng(seed)
    runs = rng.choice([0, 1, 2, 9, 30], count, p=[0.45, 0.2, 0.1, 0.15, 0.1])
    patterns = np.array([[1, 0, 0], [0, -1, 0], [0, 0, 1], [-1, 0, 0], [1, 1, 0], [0, 1, -1], [2, 0, 0]])
    t = np.zeros((int(runs.sum()) + count, 3), dtype=np.int64)
    t[np.cumsum(runs + 1) - 1] = patterns[rng.choice(len(patterns), count, p=[0.3, 0.25, 0.2, 0.1, 0.07, 0.05, 0.03])]
    return t.ravel()


def test_learned_codes_beat_a_block_with_its_own_tables_once_they_have_seen_a_layer():
    values = clustered_triples(500, 1)
    block = int_blocks.pack_ints(values, learned=_learned_from(clustered_triples(500, 2)))
    assert block[0] == int_blocks.LEARNED_RUNS and len(block) < 0.8 * len(int_blocks.pack_ints(values))  # 340 against 452 bytes
    assert int_blocks.pack_ints(values, learned=int_blocks.LearnedCodes())[0] != int_blocks.LEARNED_RUNS  # nothing learned yet


def _learned_block(kept, triple_symbols, runs, escaped_triples=(), escaped_runs=(), codes=None):
    codes = codes or int_blocks.LearnedCodes()
    run_lengths, triple_lengths = codes.lengths()
    _, triple_codes = huffman.encode(np.asarray(triple_symbols, dtype=np.int64), triple_lengths)
    _, run_codes = huffman.encode(np.minimum(np.asarray(runs, dtype=np.int64), int_blocks.LEARNED_RUN_CAP), run_lengths)
    body = (varint.encode([kept]) + int_blocks.pack_ints(np.asarray(escaped_triples, dtype=np.int64), int_blocks.PLAIN_KINDS)
            + int_blocks.pack_ints(np.asarray(escaped_runs, dtype=np.int64), int_blocks.PLAIN_KINDS)
            + varint.encode([len(triple_codes)]) + triple_codes + run_codes)
    return int_blocks.block(int_blocks.LEARNED_RUNS, body), codes


@pytest.mark.parametrize("kept, symbols, runs, escaped_triples, escaped_runs, count, message", [
    (1, [14], [3], (), (), 9, "run past its 3 triples"),  # a triple after 3 zero ones is the fourth
    (1, [14], [int_blocks.LEARNED_RUN_CAP], (), [-2], 300, "negative run"),
    (1, [13], [0], (), (), 9, "zero triple"),  # 13: (0, 0, 0), which a run would have taken
    (1, [int_blocks.ESCAPE], [0], [5, 0, 0, 1, 0, 0], (), 9, "after a learned block's escapes|hold"),
    (4, [14], [0], (), (), 9, "4 runs for 3 triples"),
    (1, [14], [0], (), (), 10, "learned block of runs for 10 values"),
])
def test_hostile_learned_blocks_are_refused(kept, symbols, runs, escaped_triples, escaped_runs, count, message):
    block, codes = _learned_block(kept, symbols, runs, escaped_triples, escaped_runs)
    with pytest.raises(OwvError, match=message):
        int_blocks.unpack_ints(Reader(block, "test"), count, learned=codes)


def test_a_learned_block_decoded_with_other_counts_is_refused_or_differs_but_never_crashes():
    values = sparse_triples(3000, 0.15, 17)
    block = int_blocks.block(int_blocks.LEARNED_RUNS, int_blocks.pack_learned(values, _learned_from(sparse_triples(3000, 0.3, 18))))
    try:
        other = int_blocks.unpack_ints(Reader(block, "test"), len(values), learned=_learned_from(values))
    except OwvError:
        return
    assert not np.array_equal(other, values)


def _activity_of(*blocks):
    activity = int_blocks.Activity()
    for block in blocks:
        activity.add(np.asarray(block).reshape(-1, 3))
    return activity


def test_activity_ranks_the_vertices_by_their_last_three_blocks():
    one = np.array([[0, 0, 0], [5, 0, 0], [1, 1, 0], [0, -1, 0], [0, 0, 0], [9, 0, 0], [0, 0, 3], [2, 0, 0]])
    activity = _activity_of(one)
    # activities 0, 5, 2, 1, 0, 9, 3, 2: the ties 0, 0 and 2, 2 by vertex index
    np.testing.assert_array_equal(activity.classes(8), [0, 6, 3, 2, 1, 7, 5, 4])
    np.testing.assert_array_equal(_activity_of(one, one, one).classes(8), activity.classes(8))
    np.testing.assert_array_equal(_activity_of(one[::-1], one, one, one).classes(8), activity.classes(8))  # 3 only
    np.testing.assert_array_equal(_activity_of(np.zeros((16, 3))).classes(16), np.arange(16) // 2)
    assert int_blocks.Activity().classes(8) is None  # a group's first inter layer
    assert _activity_of(one[:7]).classes(7) is None  # fewer vertices than classes
    learned = {}
    codes = sc._learned_codes(learned, False, 8)
    sc._count(codes, one, against=-one[::-1])  # the activity takes what was sent
    np.testing.assert_array_equal(codes[2].classes(8), _activity_of(one[::-1]).classes(8))
    assert sc._learned_codes(learned, False, 10)[2] is codes[2]  # one activity for the group's steps


def jiggling_ints(n, seed):
    """Vertex ints (3n,) of Laplacian noise whose scale grows with the vertex index, so that an
    activity of earlier such ints ranks the vertices as the next ones' magnitudes do."""
    scale = np.repeat(np.geomspace(0.2, 40, n), 3)
    return np.random.default_rng(seed).laplace(0, scale).round().astype(np.int64)


def test_ints_in_rice_codes_by_activity_round_trip_and_beat_one_code():
    activity = _activity_of(jiggling_ints(2000, 1), jiggling_ints(2000, 2))
    values = jiggling_ints(2000, 3)
    block = int_blocks.pack_ints(values, activity=activity)
    assert block[0] == int_blocks.BY_ACTIVITY and len(block) < 0.9 * len(int_blocks.pack_ints(values))
    np.testing.assert_array_equal(int_blocks.unpack_ints(Reader(block, "test"), len(values), activity=activity), values)
    with pytest.raises(OwvError, match="unknown kind 35"):  # where the layer has no activity
        int_blocks.unpack_ints(Reader(block, "test"), len(values))
    with pytest.raises(OwvError, match="do not class"):
        int_blocks.unpack_ints(Reader(block, "test"), len(values), activity=int_blocks.Activity())
    shuffled = _activity_of(np.random.default_rng(4).permutation(jiggling_ints(2000, 1).reshape(-1, 3)))
    assert int_blocks.pack_ints(values, activity=shuffled)[0] != int_blocks.BY_ACTIVITY  # no pattern, no gain


@pytest.mark.parametrize("ks, tail, message", [
    ([3] * 7, b"", "without 8 Rice parameters"),
    ([3] * 7 + [17], b"\xff", "at most 16"),
    ([3] * 8, b"", "does not hold 24 values"),
    ([0] * 8, b"\xff\xff\xff\x80", "holds 25 values, expected 24"),
])
def test_hostile_blocks_by_activity_are_refused(ks, tail, message):
    block = int_blocks.block(int_blocks.BY_ACTIVITY, bytes(ks) + tail)
    with pytest.raises(OwvError, match=message):
        int_blocks.unpack_ints(Reader(block, "test"), 24, activity=_activity_of(np.arange(24)))
