"""Edgebreaker connectivity: exact round trips on closed genus-0 meshes, None for every other
mesh, and a decoder that refuses inconsistent symbol strings with a reason and gives, face for
face and error for error, what a replay of the walk gives."""

import tracemalloc

import numpy as np
import pytest

from addon.core import edgebreaker
from addon.core.edgebreaker import C, E, L, R, S, decode_connectivity, encode_connectivity
from addon.core.mesh_chunk import MAX_WALKED_VERTICES, canonical_faces
from tests.conftest import GOOD_MESHES, data_path
from tests.meshdata import load
from tests.shapes import disjoint_union, icosphere, octahedron, remove_faces, tetrahedron, torus


def word(symbols):
    return "".join(edgebreaker.SYMBOLS[s] for s in symbols)


def symbols_of(text):
    return np.array([edgebreaker.SYMBOLS.index(ch) for ch in text])


def walked_faces(symbols, n):
    """The faces of ``symbols`` by replaying the walk on Python lists, each loop listed from its
    gate ``a → b`` on: the reference the vectorized decoder must match, error for error."""
    symbols = [int(s) for s in symbols]
    if not symbols or min(symbols) < 0 or max(symbols) > S:
        raise ValueError("it has no triangle walk or a symbol outside C, L, R, E, S")
    if symbols.count(C) != n - 3:
        raise ValueError(f"its triangle walk reaches {symbols.count(C) + 3} vertices, not {n}")
    depth = np.cumsum([(s == S) - (s == E) for s in symbols])
    if symbols[-1] != E or depth[-1] != -1 or (depth[:-1] < 0).any():
        raise ValueError("its triangle walk does not nest (every split must close before the last loop)")

    def closed_length(start):  # the length of the loop the symbols from ``start`` to their E close
        total, open_splits = 0, 0
        for s in symbols[start:]:
            total += int(edgebreaker._WEIGHT[s])
            open_splits += (s == S) - (s == E)
            if open_splits < 0:
                return total

    loop, pending, faces, reached = [2, 1, 0], [], [[0, 1, 2]], 3
    for t, s in enumerate(symbols):
        a, b = loop[0], loop[1]
        if s == C:
            x, reached = reached, reached + 1
            loop = [x] + loop[1:] + [a]
        elif s in (L, R):
            if len(loop) < 4:
                raise ValueError(f"its triangle walk takes an {edgebreaker.SYMBOLS[s]} on a loop of {len(loop)} vertices")
            x = loop[-1] if s == L else loop[2]
            loop = [x] + loop[1:-1] if s == L else [a] + loop[2:]
        elif s == E:
            if len(loop) != 3:
                raise ValueError(f"its triangle walk closes a loop of {len(loop)} vertices")
            x = loop[2]
            loop = pending.pop() if pending else loop
        else:
            j = closed_length(t + 1) - 1
            if not 2 <= j <= len(loop) - 3:
                raise ValueError(f"its triangle walk splits a loop of {len(loop)} vertices {j} vertices on")
            x = loop[1 + j]
            pending.append([a] + loop[1 + j:])
            loop = [x] + loop[1:1 + j]
        faces.append([x, a, b])
    return np.array(faces)


def round_trip(F, n):
    symbols, order = encode_connectivity(F, n)
    faces = decode_connectivity(symbols, n)
    np.testing.assert_array_equal(canonical_faces(order[faces]), canonical_faces(F))
    np.testing.assert_array_equal(np.sort(order), np.arange(n))
    np.testing.assert_array_equal(order[:3], F[0])  # the first face's corners are numbered 0, 1, 2
    assert len(symbols) == len(F) - 1 and np.count_nonzero(symbols == C) == n - 3
    return symbols


def test_the_tetrahedron_by_hand():
    # First face 0 1 2; across its edge 1 → 2 the new vertex 3 (C); across 3 → 1 the vertex
    # after 1 on the loop, 0 (R); the last triangle closes the loop 2 3 0 (E).
    V, F = tetrahedron()
    assert word(round_trip(F, len(V))) == "CRE"
    faces = decode_connectivity(symbols_of("CRE"), 4)
    np.testing.assert_array_equal(faces, [[0, 1, 2], [3, 2, 1], [0, 3, 1], [2, 3, 0]])


def test_the_octahedron_walks_without_a_split():
    V, F = octahedron()
    assert word(round_trip(F, len(V))) == "CCRCRRE"


@pytest.mark.parametrize("name", GOOD_MESHES)
def test_every_shared_mesh_comes_back_exactly(name):
    V, F = load(data_path("meshes", name))
    symbols = round_trip(F, len(V))
    assert np.count_nonzero(symbols == S) == np.count_nonzero(symbols == E) - 1


def test_a_scrambled_vertex_order_gives_the_same_faces():
    V, F = icosphere(3)
    perm = np.random.default_rng(1).permutation(len(V))
    round_trip(np.argsort(perm)[F], len(V))


@pytest.mark.parametrize("case", ["open", "genus 1", "two components", "pinched vertex", "unused vertex",
                                  "repeated face", "flipped face"])
def test_only_closed_connected_manifold_genus_0_meshes_are_walked(case):
    V, F = icosphere(1)
    n = len(V)
    if case == "open":
        F = remove_faces(V, F, [0])[1]
    elif case == "genus 1":
        V, F = torus()
        n = len(V)
    elif case == "two components":
        V, F = disjoint_union(tetrahedron(), tetrahedron())
        n = len(V)
    elif case == "pinched vertex":  # two tetrahedra sharing vertex 0: every edge closed, one vertex with two fans
        _, T = tetrahedron()
        F = np.vstack([T, np.where(T == 0, 0, T + 3)])
        n = 7
    elif case == "unused vertex":
        n += 1
    elif case == "repeated face":
        F = np.vstack([F, F[:1]])
    else:
        F = F.copy()
        F[0] = F[0, ::-1]
    assert encode_connectivity(F, n) is None


@pytest.mark.parametrize("text, n, reason", [
    ("", 3, "no triangle walk"),
    ("CRX", 4, "outside C, L, R, E, S"),
    ("CRE", 5, "reaches 4 vertices, not 5"),
    ("CER", 4, "does not nest"),
    ("CRR", 4, "does not nest"),
    ("LE", 3, "an L on a loop of 3"),
    ("RE", 3, "an R on a loop of 3"),
    ("CE", 4, "closes a loop of 4"),
    ("SEE", 3, "splits a loop of 3"),
])
def test_inconsistent_symbols_are_refused_with_a_reason(text, n, reason):
    symbols = np.array([edgebreaker.SYMBOLS.find(ch) % 8 for ch in text], dtype=np.int64)  # X → 7
    with pytest.raises(ValueError, match=reason):
        decode_connectivity(symbols, n)


def test_random_and_mutated_symbol_strings_decode_as_the_walk_does():
    rng = np.random.default_rng(0)
    decoded = refused = 0
    for shape in (tetrahedron(), octahedron(), icosphere(1), icosphere(2)):
        real, _ = encode_connectivity(shape[1], len(shape[0]))
        for trial in range(300):
            if trial % 2:
                symbols = real.astype(np.int64).copy()
                symbols[rng.integers(len(symbols), size=rng.integers(1, 4))] = rng.integers(0, 5, size=1)
            else:
                symbols = rng.choice(5, size=rng.integers(1, 60), p=[0.45, 0.1, 0.3, 0.1, 0.05])
            n = int(np.count_nonzero(symbols == C)) + 3
            try:
                expected = walked_faces(symbols, n)
            except ValueError as error:
                with pytest.raises(ValueError) as raised:
                    decode_connectivity(symbols, n)
                assert str(raised.value) == str(error)
                refused += 1
                continue
            np.testing.assert_array_equal(decode_connectivity(symbols, n), expected)
            decoded += 1
    assert decoded > 50 and refused > 500  # some mutations keep a consistent walk (a different mesh)


@pytest.mark.parametrize("name", GOOD_MESHES)
def test_every_shared_mesh_decodes_face_for_face_as_the_walk_does(name):
    V, F = load(data_path("meshes", name))
    symbols, _ = encode_connectivity(F, len(V))
    np.testing.assert_array_equal(decode_connectivity(symbols, len(V)), walked_faces(symbols, len(V)))


def test_a_walk_at_the_vertex_limit_decodes_in_bounded_memory():
    # long loops split many times over, which a replay of the walk on the loops paid for in time
    n = MAX_WALKED_VERTICES
    splits = n // 4
    symbols = np.array([C] * (n - 3) + [S, E] * splits + [R] * (n - 3 - 2 * splits) + [E], dtype=np.uint8)
    tracemalloc.start()
    try:
        faces = decode_connectivity(symbols, n)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert faces.shape == (2 * n - 4, 3) and faces.min() == 0 and faces.max() == n - 1
    assert peak < 4 * faces.nbytes  # 82 MiB for 24 MiB of faces


@pytest.mark.parametrize("text, split_face, rest", [
    # C⁴ grows the first loop to 1 0 2 3 4 5 6 with the gate 6 → 1; S's first part closes with
    # E (3 vertices: the split vertex is 2, two after 1) or with R R E (5: vertex 4, two before 6).
    ("CCCCSERRE", [2, 6, 1], [[0, 2, 1], [3, 6, 2], [4, 6, 3], [5, 6, 4]]),
    ("CCCCSRREE", [4, 6, 1], [[0, 4, 1], [2, 4, 0], [3, 4, 2], [5, 6, 4]]),
])
def test_a_split_lands_where_its_first_part_closes(text, split_face, rest):
    faces = decode_connectivity(symbols_of(text), 7)
    grown = [[0, 1, 2], [3, 2, 1], [4, 3, 1], [5, 4, 1], [6, 5, 1]]
    np.testing.assert_array_equal(faces, grown + [split_face] + rest)
