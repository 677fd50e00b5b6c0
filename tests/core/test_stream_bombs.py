"""Hand-made hostile streams: a few kilobytes that claim huge meshes or sequences.

Each is refused with OwvError, and the decoder's traced allocations stay far below what the
claims would need (numpy reports its buffers to tracemalloc).
"""

import struct
import tracemalloc

import numpy as np
import pytest

from addon.core import compress, mesh_chunk, owv_stream, sequence_codec, varint
from addon.core.owv_stream import OwvError

MiB = 1 << 20


def _blob(raw):
    packed = varint.pack(raw)
    return struct.pack("<I", len(packed)) + packed


def _mesh_payload(n, m, first_steps=b"", second_corners=b""):
    """A MESH chunk claiming ``n`` vertices and ``m`` faces, every value an LZMA-packed run of zeros."""
    faces = _blob(first_steps or bytes(m)) + _blob(second_corners or bytes(m)) + _blob(bytes(m))
    return struct.pack("<IIBB", n, m, 12, 0) + faces + _blob(bytes(n)) + _blob(bytes(n))


def _mesh_stream(n, m):
    header = compress.StreamHeader(65, "bior4.4", 2, 0.01, np.zeros(3), -np.ones(3), np.ones(3), n, [100.0])
    return (owv_stream.header_bytes() + owv_stream.chunk("HEAD", compress._header_payload(header))
            + owv_stream.chunk("MESH", _mesh_payload(n, m)))


def _peak_while_refused(decode, data, match):
    tracemalloc.start()
    try:
        with pytest.raises(OwvError, match=match):
            decode(data)
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


def test_a_mesh_stream_claiming_more_vertices_than_the_limit_allocates_nothing():
    data = _mesh_stream(compress.MAX_VERTICES + 1, 2)
    assert _peak_while_refused(compress.decode, data, "limits") < 4 * MiB


def test_a_mesh_chunk_may_not_claim_more_than_two_faces_per_vertex():
    data = _mesh_stream(1000, 2001)
    assert _peak_while_refused(compress.decode, data, "at most 2 faces per vertex") < 4 * MiB


def test_a_zero_filled_mesh_at_the_limits_is_refused_within_bounded_memory():
    n = compress.MAX_VERTICES
    data = _mesh_stream(n, 2 * n)
    assert len(data) < 64 * 1024  # LZMA packs the zeros into a few kilobytes
    # the faces alone are 2n × 3 int64 = 192 MiB; the varint decoding adds no per-byte int64 arrays
    # (zero second corners continue a fan, which the first face cannot)
    assert _peak_while_refused(compress.decode, data, "continuing a fan") < 480 * MiB


def test_faces_that_repeat_a_vertex_are_refused():
    payload = _mesh_payload(8, 4, first_steps=bytes([0, 2, 2, 2]), second_corners=bytes([2, 2, 2, 2]))
    with pytest.raises(OwvError, match="repeat a vertex"):
        mesh_chunk.decode_mesh(payload, 8)


def test_the_encoders_refuse_what_the_decoders_would():
    with pytest.raises(ValueError, match="fewer than 2 per vertex"):
        mesh_chunk.encode_mesh(np.zeros((9, 3), dtype=np.int64), np.zeros((4, 2)))
    with pytest.raises(ValueError, match="at most 4,194,304 vertices"):
        compress.encode(np.zeros((compress.MAX_VERTICES + 1, 3)), np.zeros((65 * 65, 3)), 65)


def test_a_sequence_header_claiming_too_many_vertex_layers_allocates_nothing():
    for vertices, layers in ((1_000_000, 100), (compress.MAX_VERTICES + 1, 1)):
        header = sequence_codec.SequenceHeader(vertices, layers, 65, "bior4.4", 2, 0.01, np.zeros(3), "inter", 0, 8)
        data = (owv_stream.header_bytes() + owv_stream.chunk("SEQH", sequence_codec._header_payload(header))
                + owv_stream.chunk("MESH", _mesh_payload(vertices, 2)))
        assert _peak_while_refused(sequence_codec.decode_sequence, data, "vertices × layers") < 4 * MiB


def test_sequence_size_limits_name_the_numbers():
    assert sequence_codec.size_problem(5261, 19) is None
    assert "split the sequence" in sequence_codec.size_problem(1 << 20, 40)
    assert "at most 4,194,304 vertices" in sequence_codec.size_problem(compress.MAX_VERTICES + 1, 1)


def test_coefficients_that_overflow_the_quantizer_are_refused():
    from dataclasses import replace

    from headless.bench.fuzz import ellipsoid_stream

    chunks = owv_stream.read_chunks(ellipsoid_stream())
    header, _ = compress._read_header(chunks[0][1])
    forged = owv_stream.header_bytes() + owv_stream.chunk("HEAD", compress._header_payload(replace(header, step=1e308)))
    forged += b"".join(owv_stream.chunk(kind, body) for kind, body, _ in chunks[1:])
    with np.errstate(all="raise"), pytest.raises(OwvError, match="non-finite"):
        compress.decode(forged)
