"""Edgebreaker connectivity coding of closed genus-0 triangle meshes (Rossignac 1999).

The encoder walks the triangles from the first one. The visited triangles form a disk whose
boundary loops (one, or several once the disk touches itself) are cycles of vertices; the next
triangle lies across the current *gate* edge ``a → b`` of the current loop, and one symbol says
where its third vertex ``x`` is:

- ``C`` a vertex not reached yet (the walk numbers it next): the loop grows to ``… a x b …``;
- ``L`` the loop's vertex before ``a``, ``R`` the one after ``b``: the loop loses ``a`` or ``b``;
- ``E`` both: the loop was this triangle's three vertices and closes;
- ``S`` elsewhere on the loop, which the triangle splits in two; the part after ``b`` is walked
  first, the part before ``a`` when that one has closed.

The walk then goes on across the new edge ``x → b`` (C, L, S) or ``a → x`` (R). One symbol per
triangle after the first: cactus (10,518 triangles) packs its symbols into 1.4 KB, where the
fan coder's corner offsets took 12.5 KB.

The decoder needs no walk: every step is a sort or a cumulative sum over all symbols.

- The symbols are a preorder of the walk's tree of triangles, whose child across ``x → b`` (C,
  L, S) comes first and across ``a → x`` (R, S) second. A subtree ends where the count of open
  splits (S opens, E closes) first falls below its value before the subtree.
- Loop lengths come from weights: C adds a vertex to a loop, L and R remove one, E closes a
  loop of three and S splits one, so −1, 1, 1, 3, −1 summed over a subtree give the length of
  the loop it closes. That length is where an S lands, and every check the walk would make
  (an L or R on a loop of 4 or more, an E on 3, an S inside its loop) is one comparison per
  symbol; the first failure is reported.
- Cut along the edges the walk never crosses, the mesh opens into a polygon. Its boundary, from
  the first gate's ``b`` to its ``a``, lists each tip ``x`` after its first subtree's tips and
  before its second's (an in-order of the tree); a triangle's ``a`` and ``b`` lie just past its
  subtree's ends.
- The cut edges form a spanning tree of the vertices and the boundary walks around it. Each
  boundary step of an L, R or E triangle is glued to a later one, the way brackets match, so a
  boundary position is the vertex first reached at its bracket depth by the last opening step.

Horse (97k triangles): encode 0.34 s with its mesh checks, decode 12 ms. Stop 39's decoder
replayed the walk on the loops, one Python step per triangle and more to reach a split's
vertex: 56 ms on the horse, 12 s on a 164k-vertex icosphere (0.05 s now).
"""

import numpy as np

from .topology import component_labels, opposite_corners, vertex_fan_counts

C, L, R, E, S = range(5)
SYMBOLS = "CLRES"
_WEIGHT = np.array([-1, 1, 1, 3, -1])  # the loop length a run of symbols closes, summed


def _is_walkable(F, n):
    """Genus 0 (n − e + m = 2), connected, and every vertex used and on a single fan of faces."""
    if n - 3 * len(F) // 2 + len(F) != 2:
        return False
    return component_labels(n, F)[0] == 1 and bool((vertex_fan_counts(n, F) == 1).all())


def encode_connectivity(F, n):
    """Edgebreaker symbols of ``F`` (m, 3) over ``n`` vertices.

    Returns ``(symbols (m − 1,) uint8, order (n,) int64)``, ``order[k]`` being the vertex the
    walk numbers ``k`` (the first face's corners are 0, 1, 2), so that
    ``order[decode_connectivity(symbols, n)]`` are the faces of ``F`` (rotated and reordered);
    None when ``F`` is not a closed, connected, vertex-manifold genus-0 mesh using every vertex.
    """
    F = np.asarray(F, dtype=np.int64)
    if len(F) < 4:
        return None
    O = opposite_corners(F, n)
    if O is None or not _is_walkable(F, n):
        return None
    vertex, opposite = F.ravel().tolist(), O.tolist()
    reached, visited = bytearray(n), bytearray(len(F))
    order = vertex[:3]
    for v in order:
        reached[v] = 1
    visited[0] = 1
    c = opposite[0]  # tip corner of the triangle across the first face's edge 1 → 2
    pending, symbols = [], bytearray()
    while True:
        visited[c // 3] = 1
        x, base = vertex[c], c - c % 3
        right, left = opposite[base + (c + 1) % 3], opposite[base + (c + 2) % 3]  # across x → b, a → x
        if not reached[x]:
            symbols.append(C)
            reached[x] = 1
            order.append(x)
            c = right
        elif visited[right // 3]:
            if visited[left // 3]:
                symbols.append(E)
                if not pending:
                    break
                c = pending.pop()
            else:
                symbols.append(R)
                c = left
        elif visited[left // 3]:
            symbols.append(L)
            c = right
        else:
            symbols.append(S)
            pending.append(left)
            c = right
    return np.frombuffer(bytes(symbols), dtype=np.uint8), np.array(order, dtype=np.int64)


def _subtree_ends(symbols):
    """For each symbol (the walk's triangles in order, a preorder of its tree), the index of
    the last one in its subtree; ValueError when the symbols do not nest (every S closed by a
    later E, the last symbol the E of the first loop).

    A subtree ends at the first symbol whose count of open splits (S opens, E closes) falls one
    below the count before the subtree's root; the count moves by at most 1 a symbol, so that is
    the first later symbol at exactly that count, found by one sort and a binary search."""
    count = len(symbols)
    depth = np.cumsum((symbols == S).astype(np.int64) - (symbols == E))
    if symbols[-1] != E or depth[-1] != -1 or (depth[:-1] < 0).any():
        raise ValueError("its triangle walk does not nest (every split must close before the last loop)")
    by_depth = np.argsort(depth, kind="stable")  # by depth, then index
    sorted_keys = (depth[by_depth] + 1) * (count + 1) + by_depth
    depth[1:] = depth[:-1]  # the count before each symbol
    depth[0] = 0
    return by_depth[np.searchsorted(sorted_keys, depth * (count + 1) + np.arange(count))]


def _check_loops(symbols, end, first_end):
    """ValueError for the first symbol its loop cannot take: an L or R on a loop of 3, an E on
    a loop of other than 3, an S whose split vertex is not inside its loop.

    ``end`` and ``first_end`` (k,): the last symbol of each one's subtree and of its first
    child's (itself when it has none)."""
    count = len(symbols)
    total = np.cumsum(_WEIGHT[symbols])
    closes = total[end] - np.concatenate([[0], total[:-1]])  # the length of the loop each subtree closes
    is_s = symbols == S
    split = np.where(is_s, np.append(closes[1:], 0) - 1, 0)  # an S's x is this many vertices after b
    # Inside a split's first part the walk's loop is the length the subtree closes; elsewhere
    # it is off by as much as the whole walk's closing length is off the first loop's 3.
    inside_split = np.zeros(count + 1, dtype=np.int64)
    np.add.at(inside_split, np.flatnonzero(is_s) + 1, 1)
    np.add.at(inside_split, first_end[is_s] + 1, -1)
    loop = closes + np.where(np.cumsum(inside_split[:-1]) > 0, 0, 3 - total[-1])
    side = (symbols == L) | (symbols == R)
    bad = (side & (loop < 4)) | ((symbols == E) & (loop != 3)) | (is_s & ((split < 2) | (split > loop - 3)))
    if not bad.any():
        return
    i = int(np.argmax(bad))
    symbol, length = int(symbols[i]), int(loop[i])
    if symbol == E:
        raise ValueError(f"its triangle walk closes a loop of {length} vertices")
    if symbol == S:
        raise ValueError(f"its triangle walk splits a loop of {length} vertices {int(split[i])} vertices on")
    raise ValueError(f"its triangle walk takes an {SYMBOLS[symbol]} on a loop of {length} vertices")


def _boundary(symbols, end, first_end):
    """Positions of each triangle's ``x``, ``a`` and ``b`` (k,) on the boundary of the cut-open
    mesh: the first gate's ``b`` at 0, then every tip ``x`` after its first subtree's tips and
    before its second's, the first gate's ``a`` at k + 1 and vertex 0 at k + 2."""
    index = np.arange(len(symbols))
    tip = np.empty(len(symbols), dtype=np.int64)
    tip[np.lexsort((-index, first_end))] = 1 + index
    second_size = np.where(symbols == S, end - first_end, np.where(symbols == R, end - index, 0))
    return tip, tip + second_size + 1, tip - 1 - (first_end - index)


def _glued_vertices(symbols, tip, n):
    """The vertex number (k + 3,) at each boundary position: the boundary walks around the
    spanning tree of the cut edges, each step of an L, R or E triangle glued to a later one as
    brackets match, so a position is the vertex the last opening step at its depth reached."""
    ring = len(symbols) + 3
    opens = np.zeros(ring, dtype=bool)  # boundary step q → q + 1
    opens[tip[(symbols == R) | (symbols == E)] - 1] = True
    opens[tip[(symbols == L) | (symbols == E)]] = True
    depth = np.zeros(ring, dtype=np.int64)
    np.cumsum(np.where(opens[:-1], 1, -1), out=depth[1:])
    by_depth = np.argsort(depth, kind="stable")
    arrives = np.concatenate([[True], opens[:-1]])[by_depth]  # reached by an opening step
    corner = np.empty(ring, dtype=np.int64)  # which vertex of the cut tree a position is
    corner[by_depth] = np.cumsum(arrives) - 1
    numbered = np.concatenate([[0], tip[symbols == C], [ring - 2, ring - 1]])  # b, the C tips, a, vertex 0
    if corner.max() != n - 1 or len(np.unique(corner[numbered])) != n:  # defensive: the loop checks exclude it
        raise ValueError("its triangle walk glues its boundary inconsistently")
    number = np.empty(n, dtype=np.int64)
    number[corner[numbered]] = np.concatenate([[1], np.arange(3, n), [2, 0]])
    return number[corner]


def decode_connectivity(symbols, n):
    """Faces (len(symbols) + 1, 3) int64 in walk numbers from Edgebreaker ``symbols``.

    Raises ValueError naming the first inconsistency: a symbol outside C L R E S, a walk that
    does not nest, a vertex count other than ``n``, or a symbol its loop cannot take.
    """
    symbols = np.asarray(symbols)
    if not len(symbols) or symbols.min() < 0 or symbols.max() > S:
        raise ValueError("it has no triangle walk or a symbol outside C, L, R, E, S")
    symbols = symbols.astype(np.int8)
    if np.count_nonzero(symbols == C) != n - 3:
        raise ValueError(f"its triangle walk reaches {np.count_nonzero(symbols == C) + 3} vertices, not {n}")
    end = _subtree_ends(symbols)
    has_first = (symbols == C) | (symbols == L) | (symbols == S)  # a child across x → b, walked first
    first_end = np.where(has_first, np.append(end[1:], 0), np.arange(len(symbols)))  # that child is the next symbol
    _check_loops(symbols, end, first_end)
    tip, a, b = _boundary(symbols, end, first_end)
    del end, first_end
    vertex = _glued_vertices(symbols, tip, n)
    faces = np.empty((len(symbols) + 1, 3), dtype=np.int64)
    faces[0] = 0, 1, 2
    faces[1:, 0], faces[1:, 1], faces[1:, 2] = vertex[tip], vertex[a], vertex[b]
    return faces
