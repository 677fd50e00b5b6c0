"""Property-based fuzzing of both decoders with hypothesis (fixed seed, a few hundred cases per
stream kind): a mutated stream decodes to well-formed arrays or raises OwvError, within 2 s."""

import functools
from datetime import timedelta

import numpy as np
import pytest

from addon.core import compress, int_blocks, owv_stream, sequence_codec
from addon.core.owv_stream import OwvError
from addon.core.sequence_codec import decode_sequence
from headless.bench import fuzz

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings, strategies as st  # noqa: E402

STREAMS = {"mesh": (fuzz.ellipsoid_stream, "HEAD"), "sequence": (fuzz.sequence_stream, "SEQH"),
           "handles": (fuzz.bending_stream, "SEQH"), "triples": (fuzz.triples_stream, "SEQH"),
           "runs": (fuzz.runs_stream, "SEQH"), "learned": (fuzz.learned_stream, "SEQH"),
           "activity": (fuzz.activity_stream, "SEQH"),
           "network": (fuzz.network_stream, "SEQH"), "positions": (fuzz.positions_stream, "SEQH"),
           "interpolated": (fuzz.interpolated_stream, "SEQH")}
FUZZ = settings(max_examples=300, derandomize=True, database=None, deadline=timedelta(seconds=2),
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


@functools.cache
def stream(kind):
    return STREAMS[kind][0]()


@st.composite
def mutated(draw, kind):
    data = stream(kind)
    chunks = owv_stream.read_chunks(data)
    how = draw(st.sampled_from(["truncate", "flip bits", "edit and reseal", "reorder chunks", "replace header",
                                "repeat a chunk"]))
    blob = bytearray(data)
    if how == "truncate":
        return bytes(blob[:draw(st.integers(0, len(blob) - 1))])
    if how == "flip bits":
        for position, bit in draw(st.lists(st.tuples(st.integers(0, len(blob) - 1), st.integers(0, 7)),
                                           min_size=1, max_size=8)):
            blob[position] ^= 1 << bit
        return bytes(blob)
    if how == "edit and reseal":
        for position, value in draw(st.lists(st.tuples(st.integers(6, len(blob) - 1), st.integers(0, 255)),
                                             min_size=1, max_size=4)):
            blob[position] = value
        return fuzz.reseal(bytes(blob))
    if how == "reorder chunks":
        order = draw(st.permutations(range(len(chunks))))
        return owv_stream.header_bytes() + b"".join(owv_stream.chunk(*chunks[i][:2]) for i in order)
    if how == "replace header":
        payload = draw(st.binary(max_size=96))
        return (owv_stream.header_bytes() + owv_stream.chunk(STREAMS[kind][1], payload)
                + b"".join(owv_stream.chunk(*c[:2]) for c in chunks[1:]))
    index = draw(st.integers(0, len(chunks) - 1))
    return (owv_stream.header_bytes() + b"".join(owv_stream.chunk(*c[:2]) for c in chunks)
            + owv_stream.chunk(*chunks[index][:2]))


@FUZZ
@given(mutated("mesh"))
def test_mesh_decoder_refuses_or_decodes(candidate):
    try:
        decoded = compress.decode(candidate, all_layers=True)
    except OwvError:
        return
    size = decoded.header.size
    assert all(p.shape == (size * size, 3) and np.isfinite(p).all() for p in decoded.layer_positions)


def _check_sequence(candidate):
    try:
        decoded = decode_sequence(candidate)
    except OwvError:
        return
    assert decoded.frames.shape[1:] == (decoded.header.vertices, 3) and np.isfinite(decoded.frames).all()
    assert decoded.faces.min() >= 0 and decoded.faces.max() < decoded.header.vertices


@FUZZ
@given(mutated("sequence"))
def test_sequence_decoder_refuses_or_decodes(candidate):
    _check_sequence(candidate)


@settings(FUZZ, max_examples=100)  # each decode runs Laplacian solves: fewer cases
@given(mutated("handles"))
def test_handle_predicted_sequences_are_refused_or_decoded(candidate):
    _check_sequence(candidate)


@FUZZ
@given(mutated("triples"))
def test_sequences_with_huffman_blocks_are_refused_or_decoded(candidate):
    _check_sequence(candidate)


@FUZZ
@given(mutated("runs"))
def test_sequences_with_blocks_of_runs_are_refused_or_decoded(candidate):
    _check_sequence(candidate)


@settings(FUZZ, max_examples=150)  # eight layers a decode: fewer cases
@given(mutated("learned"))
def test_sequences_with_blocks_in_learned_codes_are_refused_or_decoded(candidate):
    _check_sequence(candidate)


@settings(FUZZ, max_examples=150)  # six layers a decode: fewer cases
@given(mutated("activity"))
def test_sequences_with_blocks_by_activity_are_refused_or_decoded(candidate):
    _check_sequence(candidate)


@FUZZ
@given(mutated("positions"))
def test_sequences_with_predicted_positions_and_a_lehmer_order_are_refused_or_decoded(candidate):
    _check_sequence(candidate)


@settings(FUZZ, max_examples=150)  # layer 1's decode factorizes: fewer cases
@given(mutated("interpolated"))
def test_sequences_with_interpolated_handle_offsets_are_refused_or_decoded(candidate):
    _check_sequence(candidate)


@settings(FUZZ, max_examples=100)  # each decode runs Laplacian solves: fewer cases
@given(mutated("network"))
def test_model_coded_sequences_with_a_network_are_refused_or_decoded(candidate):
    _check_sequence(candidate)


def test_the_unmutated_streams_decode():
    assert compress.decode(stream("mesh")).header.size == 65
    assert len(decode_sequence(stream("sequence")).frames) == 6
    assert [kind for kind, _, _ in owv_stream.read_chunks(stream("handles"))][:3] == ["SEQH", "MESH", "HNDL"]
    assert fuzz.integer_block_kinds(stream("triples")).count(int_blocks.TRIPLES) >= 1
    assert len(decode_sequence(stream("triples")).frames) == 4
    assert fuzz.integer_block_kinds(stream("runs")).count(int_blocks.RUNS) >= 2
    assert len(decode_sequence(stream("runs")).frames) == 4
    assert fuzz.integer_block_kinds(stream("learned")).count(int_blocks.LEARNED_RUNS) >= 2
    assert any(flags & sequence_codec._POSITIONS and kinds[-1] == int_blocks.LEARNED_RUNS
               for flags, kinds in fuzz.layer_block_kinds(stream("learned")))  # against the neighbours' too
    assert len(decode_sequence(stream("learned")).frames) == 8
    assert [kinds[-1] == int_blocks.BY_ACTIVITY for _, kinds in fuzz.layer_block_kinds(stream("activity"))] == [
        False, False, True, True, True, True]
    assert [kind for kind, _, _ in owv_stream.read_chunks(stream("network"))].count("MODL") == 3
    assert len(decode_sequence(stream("network")).frames) == 4
    chunks = owv_stream.read_chunks(stream("positions"))
    assert chunks[1][1][9] == 3 and chunks[2][1][0] & sequence_codec._POSITIONS  # Lehmer order, predicted positions
    assert len(decode_sequence(stream("positions")).frames) == 4
    flags = [body[0] for kind, body, _ in owv_stream.read_chunks(stream("interpolated")) if kind == "FRAM"]
    assert flags[1] & sequence_codec._HANDLES and flags[2] & sequence_codec._INTERPOLATED
    assert [f & sequence_codec._POSITIONS for f in flags] == [0, 32, 32, 0, 32]  # ints on their neighbours'
    assert len(decode_sequence(stream("interpolated")).frames) == 5
