"""The compact MESH chunk: exact connectivity (up to face order and rotation) and quantized positions."""

import numpy as np
import pytest

from addon.core import edgebreaker, huffman, mesh_chunk, permutation
from addon.core.mesh_chunk import NO_POSITIONS, canonical_faces, decode_mesh, encode_mesh, encode_mesh_parts
from addon.core.octahedral import sphere_to_square
from addon.core.owv_stream import OwvError
from tests.conftest import data_path
from tests.meshdata import load
from tests.shapes import icosphere


def mesh(shuffle):
    V, F = icosphere(3)
    if shuffle:  # a scrambled vertex order: the traversal is then cheaper than the input order
        perm = np.random.default_rng(3).permutation(len(V))
        V, F = V[perm], np.argsort(perm)[F]
    return F, sphere_to_square(V)


@pytest.mark.parametrize("shuffle", [False, True])
def test_round_trip_keeps_vertex_order_and_oriented_triangles(shuffle):
    F, UV = mesh(shuffle)
    F_out, UV_out = decode_mesh(encode_mesh(F, UV), len(UV))
    np.testing.assert_array_equal(canonical_faces(F_out), canonical_faces(F))
    assert np.abs(UV_out - UV).max() <= 1.0 / (2 ** mesh_chunk.UV_BITS - 1) + 1e-12


@pytest.mark.parametrize("bits", [1, 9, 16])
def test_positions_round_to_the_requested_bits(bits):
    F, UV = mesh(False)
    payload = encode_mesh(F, UV, bits)
    _, UV_out = decode_mesh(payload, len(UV))
    assert np.abs(UV_out - UV).max() <= 1.0 / (2 ** bits - 1) + 1e-12
    assert len(np.unique(UV_out)) <= 2 ** bits
    if bits < 16:
        assert len(payload) < len(encode_mesh(F, UV, bits + 4))


@pytest.mark.parametrize("bits", [0, 17])
def test_refuses_position_bits_outside_1_to_16(bits):
    F, UV = mesh(False)
    with pytest.raises(ValueError, match="1 to 16 bits"):
        encode_mesh(F, UV, bits)


@pytest.mark.parametrize("size", [3, 65, 129, 257, 4097])
def test_sequence_positions_resolve_about_a_quarter_pixel(size):
    levels = 2 ** mesh_chunk.uv_bits_for(size)
    assert 4 * (size - 1) <= levels < 8 * (size - 1)


def test_canonical_faces_keep_orientation():
    F = np.array([[2, 0, 1], [3, 1, 0]])
    np.testing.assert_array_equal(canonical_faces(F), [[0, 1, 2], [0, 3, 1]])


@pytest.fixture
def fans_only(monkeypatch):
    """The fan coder, as for a mesh Edgebreaker cannot walk."""
    monkeypatch.setattr(mesh_chunk, "_edgebreaker", lambda F, n: None)


def test_scrambled_order_uses_the_traversal_and_costs_less_than_raw_indices(fans_only):
    F, UV = mesh(True)
    payload = encode_mesh(F, UV)
    assert payload[9] == 1  # traversal kind
    assert len(payload) < 0.6 * (F.size * 4 + UV.size * 2)


@pytest.fixture
def differences_only(monkeypatch):
    """Walk orders as index differences, as for a mesh too large for a Lehmer number."""
    monkeypatch.setattr(permutation, "MAX_VALUES", 0)


@pytest.mark.parametrize("shuffle", [False, True])
def test_a_closed_mesh_is_walked_and_its_connectivity_costs_a_fraction_of_the_fans(shuffle):
    F, UV = mesh(shuffle)
    payload = encode_mesh(F, UV)
    assert payload[9] in (2, 3)  # Edgebreaker kinds
    n = len(UV)
    fans = min(len(mesh_chunk._connectivity(mesh_chunk._IDENTITY, np.arange(n), F)),
               len(mesh_chunk._connectivity(mesh_chunk._TRAVERSAL, mesh_chunk._traversal(n, F), F)))
    symbols, _ = edgebreaker.encode_connectivity(F, n)
    assert len(mesh_chunk._pack(symbols)) < 0.25 * fans
    F_out, _ = decode_mesh(payload, n)
    np.testing.assert_array_equal(canonical_faces(F_out), canonical_faces(F))


def test_a_scrambled_walk_order_is_sent_as_its_lehmer_number_and_a_coherent_one_as_differences():
    F, UV = mesh(True)
    n = len(UV)
    order, _ = mesh_chunk._edgebreaker(F, n)
    scrambled = encode_mesh(F, UV)
    assert scrambled[9] == 3 and len(permutation.pack(order)) < len(mesh_chunk._walk(order))
    # renumbered in walk order, the differences are all 1
    rank = np.empty(n, dtype=np.int64)
    rank[order] = np.arange(n)
    walked = np.empty_like(UV)
    walked[rank] = UV
    coherent = encode_mesh(rank[F], walked)
    assert coherent[9] == 2 and len(coherent) < len(scrambled) - len(permutation.pack(order)) // 2
    for payload, faces, uv in ((scrambled, F, UV), (coherent, rank[F], walked)):
        F_out, UV_out = decode_mesh(payload, n)
        np.testing.assert_array_equal(canonical_faces(F_out), canonical_faces(faces))
        assert np.abs(UV_out - uv).max() <= 1.0 / (2 ** mesh_chunk.UV_BITS - 1) + 1e-12
    with pytest.raises(OwvError, match="unknown vertex order kind 3 .for a version 10 stream"):
        decode_mesh(scrambled, n, version=10)
    forged = bytearray(scrambled)
    forged[10:14] = (len(permutation.pack(order)) - 1).to_bytes(4, "little")
    with pytest.raises(OwvError, match="vertex order: a permutation of 642 values takes"):
        decode_mesh(bytes(forged), n)


def test_an_open_mesh_keeps_the_fan_coder():
    F, UV = mesh(False)
    assert encode_mesh(F[1:], UV)[9] in (0, 1)


def test_a_version_6_reader_refuses_a_walked_mesh(differences_only):
    F, UV = mesh(False)
    payload = encode_mesh(F, UV)
    with pytest.raises(OwvError, match="unknown vertex order kind 2 .for a version 6 stream"):
        decode_mesh(payload, len(UV), version=6)


def test_a_walk_claiming_a_face_count_a_closed_genus_0_mesh_cannot_have_is_refused():
    F, UV = mesh(False)
    payload = bytearray(encode_mesh(F, UV))
    payload[4:8] = (len(F) - 2).to_bytes(4, "little")
    with pytest.raises(OwvError, match="needs a closed genus-0 mesh"):
        decode_mesh(bytes(payload), len(UV))


def test_meshes_too_large_to_walk_quickly_keep_the_fan_coder(monkeypatch):
    F, UV = mesh(False)
    payload = encode_mesh(F, UV)
    monkeypatch.setattr(mesh_chunk, "MAX_WALKED_VERTICES", len(UV) - 1)
    assert encode_mesh(F, UV)[9] in (0, 1)
    with pytest.raises(OwvError, match=f"at most {len(UV) - 1:,} vertices"):
        decode_mesh(payload, len(UV))


@pytest.mark.parametrize("coder", ["walk", "fans"])
def test_hostile_payloads_raise_owv_errors(coder, monkeypatch):
    if coder == "fans":
        monkeypatch.setattr(mesh_chunk, "_edgebreaker", lambda F, n: None)
    F, UV = mesh(True)
    payload = encode_mesh(F, UV)
    with pytest.raises(OwvError, match="vertices"):
        decode_mesh(payload, len(UV) + 1)
    rng = np.random.default_rng(0)
    for _ in range(300):
        mutated = bytearray(payload)
        mutated[rng.integers(0, len(payload))] ^= 1 << int(rng.integers(0, 8))
        try:
            F_out, UV_out = decode_mesh(bytes(mutated), len(UV))
        except OwvError:
            continue
        assert F_out.min() >= 0 and F_out.max() < len(UV) and np.abs(UV_out).max() <= 1.0


def strip(count):
    """A closed thin band of ``count`` vertex pairs: about ``count / 2`` breadth-first levels."""
    k = np.arange(count)
    F = np.concatenate([np.stack([2 * k, 2 * k + 1, (2 * k + 2) % (2 * count)], axis=1),
                        np.stack([2 * k + 1, (2 * k + 3) % (2 * count), (2 * k + 2) % (2 * count)], axis=1)])
    angle = np.repeat(2 * np.pi * k / count, 2)
    UV = 0.9 * np.column_stack([np.cos(angle), np.sin(angle)]) * np.tile([1.0, 0.95], count)[:, None]
    return F, UV


def test_positions_predicted_across_levels_cost_less_than_steps(monkeypatch):
    F, UV = mesh(False)
    levels = encode_mesh(F, UV)
    with monkeypatch.context() as patch:
        patch.setattr(mesh_chunk, "max_levels", lambda n: -1)  # forces traversal steps
        steps = encode_mesh(F, UV)
    assert len(levels) < 0.95 * len(steps)  # 7 % on this sphere (LZMA with lc = 1, pb = 0)
    for payload in (levels, steps):
        F_out, UV_out = decode_mesh(payload, len(UV))
        np.testing.assert_array_equal(canonical_faces(F_out), canonical_faces(F))
        assert np.abs(UV_out - UV).max() <= 1.0 / (2 ** mesh_chunk.UV_BITS - 1) + 1e-12


def test_a_long_band_is_sent_as_steps_and_a_forged_level_walk_is_refused(monkeypatch):
    F, UV = strip(3500)
    n = len(UV)
    assert mesh_chunk._LevelPredictor(n, F, 0).level.max() > mesh_chunk.max_levels(n)
    F_out, UV_out = decode_mesh(encode_mesh(F, UV), n)  # within the bound: steps
    np.testing.assert_array_equal(canonical_faces(F_out), canonical_faces(F))
    bound = mesh_chunk.max_levels
    monkeypatch.setattr(mesh_chunk, "max_levels", lambda n: 10 ** 9)
    forged = encode_mesh(F, UV)
    monkeypatch.setattr(mesh_chunk, "max_levels", bound)
    with pytest.raises(OwvError, match="breadth-first levels"):
        decode_mesh(forged, n)


def test_faces_around_a_corner_follow_its_fan():
    F, UV = mesh(True)
    faces, follows = mesh_chunk.fan_chains(canonical_faces(F), len(UV))
    np.testing.assert_array_equal(canonical_faces(faces), canonical_faces(F))
    assert not follows[0] and follows.mean() > 0.4  # a face per fan starts it, the others follow
    previous = np.roll(faces, 1, axis=0)[follows]
    np.testing.assert_array_equal(faces[follows][:, 0], previous[:, 0])
    np.testing.assert_array_equal(faces[follows][:, 1], previous[:, 2])


def test_fans_make_the_connectivity_smaller(monkeypatch):
    _, F = load(data_path("meshes", "spot_low_resolution.obj"))  # 2,658 → 2,516 bytes
    order = mesh_chunk._traversal(F.max() + 1, F)
    with_fans = mesh_chunk._connectivity(mesh_chunk._TRAVERSAL, order, F)
    monkeypatch.setattr(mesh_chunk, "fan_chains", lambda faces, n: (faces, np.zeros(len(faces), dtype=bool)))
    assert len(with_fans) < 0.96 * len(mesh_chunk._connectivity(mesh_chunk._TRAVERSAL, order, F))


def test_a_corner_with_two_fans_or_a_repeated_edge_keeps_the_sorted_order():
    two_fans = np.array([[0, 1, 2], [0, 2, 3], [0, 3, 1], [0, 4, 5], [0, 5, 6], [0, 6, 4]])  # a loop each
    faces, follows = mesh_chunk.fan_chains(canonical_faces(two_fans), 7)
    np.testing.assert_array_equal(faces, canonical_faces(two_fans))
    assert not follows.any()
    repeated = np.array([[0, 1, 2], [0, 1, 3], [0, 2, 4]])
    faces, follows = mesh_chunk.fan_chains(canonical_faces(repeated), 5)
    np.testing.assert_array_equal(faces, canonical_faces(repeated))
    assert not follows.any()
    UV = np.zeros((7, 2))
    F_out, _ = decode_mesh(encode_mesh(two_fans, UV), 7)
    np.testing.assert_array_equal(canonical_faces(F_out), canonical_faces(two_fans))


@pytest.mark.parametrize("forged", ["first face", "another corner"])
def test_a_face_continuing_a_fan_it_does_not_share_is_refused(monkeypatch, fans_only, forged):
    F, UV = mesh(True)
    faces, follows = mesh_chunk.fan_chains(canonical_faces(F), len(UV))
    follows = follows.copy()
    if forged == "first face":
        follows[0] = True
    else:
        follows[np.flatnonzero(np.diff(faces[:, 0]))[0] + 1] = True
    monkeypatch.setattr(mesh_chunk, "fan_chains", lambda *_: (faces, follows))
    monkeypatch.setattr(mesh_chunk, "_traversal", lambda n, F: np.arange(n))
    with pytest.raises(OwvError, match="continuing a fan"):
        decode_mesh(encode_mesh(F, UV), len(UV))


def test_a_chunk_without_positions_decodes_to_the_same_faces_only_where_positions_are_optional(differences_only,
                                                                                              monkeypatch):
    V, F = icosphere(2)
    UV = np.random.default_rng(3).uniform(-1, 1, (len(V), 2))
    connectivity, positions = encode_mesh_parts(F, UV, 9)
    full, bare = encode_mesh(F, UV, 9), connectivity + NO_POSITIONS
    assert full == connectivity + positions and len(bare) < len(full)
    F_full, _ = decode_mesh(full, len(V))
    F_bare, UV_bare = decode_mesh(bare, len(V), positions_optional=True)
    np.testing.assert_array_equal(F_bare, F_full)
    assert UV_bare is None
    with pytest.raises(OwvError, match="sends no vertex positions, which this stream needs"):
        decode_mesh(bare, len(V))
    with monkeypatch.context() as patched:  # the symbols as before version 17, without their coding's kind byte
        patched.setattr(mesh_chunk, "_pack_symbols", mesh_chunk._pack)
        old_bare = encode_mesh_parts(F, UV, 9)[0] + NO_POSITIONS
    with pytest.raises(OwvError, match="unknown position kind 2"):
        decode_mesh(old_bare, len(V), version=7, positions_optional=True)
    with pytest.raises(OwvError, match="trailing bytes"):
        decode_mesh(bare + b"\0", len(V), positions_optional=True)


def test_edgebreaker_symbols_take_the_smaller_of_lzma_and_huffman_threes():
    for name, huffman_wins in (("decimated-knight.off", True), ("sphere.obj", False)):
        V, F = load(data_path("meshes", name))
        symbols, _ = edgebreaker.encode_connectivity(np.asarray(F), len(V))
        packed = mesh_chunk._pack_symbols(symbols)
        assert packed[0] == (mesh_chunk._SYMBOLS_HUFFMAN if huffman_wins else mesh_chunk._SYMBOLS_LZMA)
        assert len(packed) <= 1 + len(mesh_chunk._pack(symbols))  # the knight's: 236 against 286 bytes
        for count in (len(symbols), len(symbols) - 1):  # a last group of three, or padded
            r = mesh_chunk.Reader(mesh_chunk._pack_symbols(symbols[:count]), "mesh")
            np.testing.assert_array_equal(mesh_chunk._unpack_symbols(r, count, mesh_chunk.VERSION), symbols[:count])
            assert r.offset == len(r.data)


def _huffman_symbols(groups, lengths):
    table = np.zeros(126, dtype=np.int64)
    table[:len(lengths)] = lengths
    _, codes = huffman.encode(np.asarray(groups), table)
    return bytes([mesh_chunk._SYMBOLS_HUFFMAN]) + huffman.pack_lengths(table) + len(codes).to_bytes(4, "little") + codes


@pytest.mark.parametrize("payload, count, message", [
    (bytes([7]), 3, "unknown Edgebreaker symbol coding 7"),
    (_huffman_symbols([0, 1], [1, 1]), 4, "pads its Edgebreaker symbols"),  # group 1 ends in symbol 1
    (_huffman_symbols([0, 124], [1] + [0] * 123 + [1]) [:-1], 6, "too short|cannot hold"),
    (_huffman_symbols([0], [1] + [0] * 124 + [1]), 3, "past 124"),
])
def test_hostile_edgebreaker_symbols_are_refused(payload, count, message):
    with pytest.raises(OwvError, match=message):
        mesh_chunk._unpack_symbols(mesh_chunk.Reader(payload, "mesh"), count, mesh_chunk.VERSION)


def _sphere_walk():
    V, F = load(data_path("meshes", "sphere.obj"))  # its file order follows the surface
    symbols, order = edgebreaker.encode_connectivity(np.asarray(F), len(V))
    return V, np.asarray(F), symbols, order, edgebreaker.decode_connectivity(symbols, len(V))


def test_a_walk_order_that_follows_the_surface_goes_as_neighbour_choices():
    V, F, symbols, order, walked = _sphere_walk()
    payload = encode_mesh(F, np.zeros((len(V), 2)))
    assert payload[9] == mesh_chunk._NEIGHBOUR_WALK
    np.testing.assert_array_equal(canonical_faces(decode_mesh(payload, len(V))[0]), canonical_faces(F))
    packed = mesh_chunk._pack_neighbour_order(order, walked)
    assert len(packed) < 0.9 * len(mesh_chunk._walk(order))
    for o in (order, np.random.default_rng(4).permutation(len(V))):  # any order round trips, escapes and all
        r = mesh_chunk.Reader(mesh_chunk._pack_neighbour_order(o, walked), "mesh")
        np.testing.assert_array_equal(mesh_chunk._neighbour_order(*mesh_chunk._unpack_neighbour_order(r, len(V)),
                                                                  walked), o)
        assert r.offset == len(r.data)


def _neighbour_chunk(V, F, symbols, choices, steps):
    lengths = np.zeros(mesh_chunk._NEIGHBOUR_CHOICES + 2, dtype=np.int64)
    lengths[:-1] = huffman.code_lengths(np.bincount(choices, minlength=mesh_chunk._NEIGHBOUR_CHOICES + 1) + 1)
    _, codes = huffman.encode(choices, lengths)
    part = huffman.pack_lengths(lengths) + len(codes).to_bytes(4, "little") + codes + mesh_chunk._pack(steps)
    head = len(V).to_bytes(4, "little") + len(F).to_bytes(4, "little") + bytes([9, mesh_chunk._NEIGHBOUR_WALK])
    return head + part + mesh_chunk._pack_symbols(symbols) + NO_POSITIONS


@pytest.mark.parametrize("forge, message", [
    (lambda c, s: (np.full_like(c, 15), s[:0]), "chooses a neighbour a vertex does not have"),  # vertex 0 has none
    (lambda c, s: (np.full_like(c, mesh_chunk._NEIGHBOUR_CHOICES), np.zeros(len(c), dtype=np.int64)),
     "not a permutation"),  # every index the one before's
])
def test_hostile_neighbour_orders_are_refused(forge, message):
    V, F, symbols, order, walked = _sphere_walk()
    r = mesh_chunk.Reader(mesh_chunk._pack_neighbour_order(order, walked), "mesh")
    choices, steps = forge(*mesh_chunk._unpack_neighbour_order(r, len(V)))
    good = _neighbour_chunk(V, F, symbols, *mesh_chunk._unpack_neighbour_order(
        mesh_chunk.Reader(mesh_chunk._pack_neighbour_order(order, walked), "mesh"), len(V)))
    assert decode_mesh(good, len(V), positions_optional=True)[1] is None  # the hand-built chunk decodes unforged
    with pytest.raises(OwvError, match=message):
        decode_mesh(_neighbour_chunk(V, F, symbols, choices, steps), len(V), positions_optional=True)
    with pytest.raises(OwvError, match="unknown vertex order kind 4"):
        decode_mesh(good, len(V), version=16, positions_optional=True)
