"""Combinatorial structure of a triangle mesh: edges, boundary loops, vertex fans.

Everything here is vectorized over faces; no Python loop visits a vertex.
"""

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components, shortest_path


@dataclass
class EdgeTable:
    """Undirected edges of a triangle mesh.

    Attributes
    ----------
    edges : (e, 2) int64
        Unique undirected edges, smaller index first.
    face_edge : (m, 3) int64
        Edge index of face corner-edge ``(F[:, k], F[:, (k+1) % 3])``.
    counts : (e,) int64
        Number of faces incident to each edge.
    directed_dupes : int
        Directed half-edges that occur more than once (inconsistent orientation).
    """

    edges: np.ndarray
    face_edge: np.ndarray
    counts: np.ndarray
    directed_dupes: int


def half_edges(F):
    """Directed half-edges of every face.

    Parameters
    ----------
    F : (m, 3) int
        Triangles.

    Returns
    -------
    H : (3m, 2) int64
        Half-edge ``(F[f, k], F[f, k+1])`` at row ``3f + k``.
    """
    F = np.asarray(F, dtype=np.int64)
    return np.stack([F, np.roll(F, -1, axis=1)], axis=2).reshape(-1, 2)


def edge_table(F):
    """Build the undirected edge table of ``F`` (see :class:`EdgeTable`)."""
    F = np.asarray(F, dtype=np.int64)
    H = half_edges(F)
    n = int(F.max()) + 1
    # 1-D integer keys: np.unique on rows (axis=0) is many times slower.
    lo, hi = H.min(axis=1), H.max(axis=1)
    keys, inverse, counts = np.unique(lo * n + hi, return_inverse=True, return_counts=True)
    _, directed_counts = np.unique(H[:, 0] * n + H[:, 1], return_counts=True)
    return EdgeTable(
        edges=np.stack([keys // n, keys % n], axis=1),
        face_edge=inverse.reshape(-1, 3),
        counts=counts,
        directed_dupes=int(np.sum(directed_counts - 1)),
    )


def opposite_corners(F, n, partial=False):
    """For each corner ``3t + i`` of ``F`` (m, 3), the corner across the edge it faces, (3m,).

    None unless every directed edge occurs once and has its reverse (closed, edge-manifold,
    consistently oriented); with ``partial``, −1 for a corner whose edge has no reverse instead
    (open meshes, and a decoder's faces, which nothing vouches for; a directed edge that occurs
    twice pairs with the first of its reverses)."""
    m = len(F)
    if m == 0:
        return np.zeros(0, dtype=np.int64) if partial else None
    corner = np.arange(3 * m)
    t, i = corner // 3, corner % 3
    tail, head = F[t, (i + 1) % 3], F[t, (i + 2) % 3]
    key = tail * n + head
    by_key = np.argsort(key, kind="stable")
    sorted_keys = key[by_key]
    if not partial and (np.diff(sorted_keys) == 0).any():
        return None
    at = np.minimum(np.searchsorted(sorted_keys, head * n + tail), 3 * m - 1)
    found = sorted_keys[at] == head * n + tail
    if partial:
        return np.where(found, by_key[at], -1)
    return by_key[at] if found.all() else None


def vertex_adjacency(n, F):
    """Vertex adjacency of ``F`` (m, 3) over ``n`` vertices: (n, n) CSR, 1.0 for each pair of
    vertices sharing an edge (once, whichever faces share it), indices sorted."""
    H = half_edges(F)
    A = sp.csr_matrix((np.ones(2 * len(H)), (np.r_[H[:, 0], H[:, 1]], np.r_[H[:, 1], H[:, 0]])), shape=(n, n))
    A.data[:] = 1.0
    return A


def graph_levels(graph, root):
    """Unweighted graph distances (n,) int64 of the vertices of the adjacency ``graph`` (n, n)
    from ``root``, 0 for vertices it does not reach (and for an empty graph)."""
    if graph.shape[0] == 0:
        return np.zeros(0, dtype=np.int64)
    distance = shortest_path(graph, unweighted=True, indices=root)
    return np.where(np.isfinite(distance), distance, 0).astype(np.int64)


def component_labels(n, F):
    """Connected components of the vertices used by ``F``.

    Returns
    -------
    count : int
        Components among referenced vertices (unreferenced vertices are not counted).
    labels : (n,) int
        Component label per vertex.
    """
    H = half_edges(F)
    A = sp.coo_matrix((np.ones(len(H)), (H[:, 0], H[:, 1])), shape=(n, n))
    _, labels = connected_components(A, directed=False)
    used = np.zeros(n, dtype=bool)
    used[np.asarray(F).ravel()] = True
    return len(np.unique(labels[used])), labels


def boundary_half_edges(F):
    """Half-edges whose twin is missing, i.e. the boundary, oriented as in their face.

    Returns
    -------
    B : (b, 2) int64
    """
    H = half_edges(F)
    n = int(H.max()) + 1 if len(H) else 0
    key = H[:, 0] * n + H[:, 1]
    twin = H[:, 1] * n + H[:, 0]
    return H[~np.isin(twin, key)]


def boundary_loops(n, F):
    """Label the boundary half-edges by the loop they belong to.

    Returns
    -------
    B : (b, 2) int64
        Boundary half-edges.
    loop : (b,) int64
        Loop index of each half-edge, ``0 .. loops-1``.
    """
    B = boundary_half_edges(F)
    if len(B) == 0:
        return B, np.zeros(0, dtype=np.int64)
    A = sp.coo_matrix((np.ones(len(B)), (B[:, 0], B[:, 1])), shape=(n, n))
    _, labels = connected_components(A, directed=False)
    _, loop = np.unique(labels[B[:, 0]], return_inverse=True)
    return B, loop.astype(np.int64)


def vertex_fan_counts(n, F, table=None):
    """Number of separate face fans around each vertex.

    Two corners of the same vertex belong to one fan when their faces share an edge
    through that vertex and that edge has exactly two faces. A manifold vertex has one fan.

    Returns
    -------
    fans : (n,) int64
        0 for unreferenced vertices.
    """
    F = np.asarray(F, dtype=np.int64)
    m = len(F)
    table = table or edge_table(F)
    corner_vertex = F.ravel()
    # Corner ids: face f corner k -> 3f + k. Edge k of a face joins corners k and k+1.
    corner_a = np.arange(3 * m)
    corner_b = (np.arange(m)[:, None] * 3 + (np.arange(3)[None, :] + 1) % 3).ravel()
    edge_id = table.face_edge.ravel()
    manifold = table.counts[edge_id] == 2
    order = np.argsort(edge_id[manifold], kind="stable")
    ea, eb, ev = corner_a[manifold][order], corner_b[manifold][order], edge_id[manifold][order]
    # Each manifold edge now appears as two consecutive rows (one per face).
    first, second = slice(0, None, 2), slice(1, None, 2)
    assert np.array_equal(ev[first], ev[second])
    a1, b1, a2, b2 = ea[first], eb[first], ea[second], eb[second]
    # Match corners by vertex: a1 pairs with whichever of a2/b2 holds the same vertex.
    same = corner_vertex[a1] == corner_vertex[a2]
    links = np.concatenate([
        np.stack([a1, np.where(same, a2, b2)], axis=1),
        np.stack([b1, np.where(same, b2, a2)], axis=1),
    ])
    A = sp.coo_matrix((np.ones(len(links)), (links[:, 0], links[:, 1])), shape=(3 * m, 3 * m))
    _, corner_fan = connected_components(A, directed=False)
    pairs = np.unique(corner_vertex * (3 * m) + corner_fan)
    return np.bincount(pairs // (3 * m), minlength=n).astype(np.int64)


def _mixed(v):
    """A fixed bijection of int64 indices (n,) onto uint64 (splitmix64's finalizer): a tie-break
    with no pattern along the vertex order."""
    x = np.asarray(v, dtype=np.uint64)
    x = (x ^ (x >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    x = (x ^ (x >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return x ^ (x >> np.uint64(31))


def greedy_colouring(graph, max_rounds=None):
    """Colours (n,) of the vertices of ``graph`` (n × n sparse, symmetric, no diagonal) such
    that no edge joins two of one colour: each vertex in turn, by degree (highest first), then
    by :func:`_mixed` of its index, takes the smallest colour none of its neighbours before it
    took. Computed in rounds (Jones and Plassmann): a round colours every vertex whose
    neighbours before it are coloured, which gives the same colours as that one-by-one order.
    None if that takes more than ``max_rounds`` rounds (a hostile mesh can make a long chain
    of vertices each before the next; real meshes take a dozen or two)."""
    graph = sp.csr_matrix(graph)
    n = graph.shape[0]
    degree = np.diff(graph.indptr)
    rank = np.empty(n, dtype=np.int64)
    rank[np.lexsort((_mixed(np.arange(n)), -degree))] = np.arange(n)  # the one-by-one order
    i, j = np.repeat(np.arange(n), degree), graph.indices.astype(np.int64)
    before = rank[j] < rank[i]  # edge i–j where j comes before i
    waiting = np.bincount(i[before], minlength=n)  # neighbours before each vertex not yet coloured
    later = sp.csr_matrix((np.ones(int(before.sum()), dtype=np.int64), (j[before], i[before])), shape=(n, n))
    colour = np.full(n, -1, dtype=np.int64)
    ready = np.flatnonzero(waiting == 0)
    rounds = 0
    while len(ready):
        rounds += 1
        if max_rounds is not None and rounds > max_rounds:
            return None
        colour[ready] = _smallest_free_colours(graph, ready, colour)
        waiting -= np.bincount(later[ready].indices, minlength=n)
        waiting[ready] = -1
        ready = np.flatnonzero(waiting == 0)
    return colour


def _smallest_free_colours(graph, vertices, colour):
    """For each of ``vertices`` (r,), the smallest colour ≥ 0 none of its coloured neighbours
    has (``colour`` (n,): −1 for none yet)."""
    rows = graph[vertices]
    owner = np.repeat(np.arange(len(vertices)), np.diff(rows.indptr))
    taken = colour[rows.indices]
    owner, taken = owner[taken >= 0], taken[taken >= 0]
    width = int(taken.max(initial=0)) + 1
    pairs = np.unique(owner * width + taken)  # each vertex's distinct colours, sorted by vertex, then colour
    owner, taken = pairs // width, pairs % width
    start = np.searchsorted(owner, np.arange(len(vertices)))
    place = np.arange(len(owner)) - start[owner]  # each taken colour's rank among its vertex's
    free = np.diff(np.append(start, len(owner)))  # no gap: the count of distinct colours taken
    gaps = np.flatnonzero(taken != place)
    first_gap = np.unique(owner[gaps], return_index=True)
    free[first_gap[0]] = place[gaps[first_gap[1]]]
    return free
