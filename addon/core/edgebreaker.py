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

The decoder replays the walk on the loops as linked lists. Where an S lands needs no extra data:
the first part's length follows from the symbols up to the E that closes it (C adds a vertex
to a loop, L and R remove one, E closes a loop of three, S splits one: weights −1, 1, 1, 3, −1
sum to the length of the loop a run of symbols closes), and that E is found by bracket matching
(S opens, E closes); both are cumulative sums. The walk itself is sequential by nature — one
Python step per triangle on either side (horse, 97k triangles: encode 0.34 s with its mesh
checks, decode 0.06 s), and reaching an S's vertex from the nearer end of its loop bounds the
decoder's work by ``O(m log m)`` for any symbol string.
"""

from array import array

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


def _split_lengths(symbols):
    """For each S in order, the length of the loop part walked first; ValueError when the
    symbols do not nest (every S closed by a later E, the last symbol the E of the first loop)."""
    is_s, is_e = symbols == S, symbols == E
    depth = np.cumsum(is_s) - np.cumsum(is_e)  # open S's after each symbol
    if not is_e[-1] or depth[-1] != -1 or (depth[:-1] < 0).any():
        raise ValueError("its triangle walk does not nest (every split must close before the last loop)")
    opens, closes = np.flatnonzero(is_s), np.flatnonzero(is_e)[:-1]
    by_depth = np.lexsort((opens, depth[opens]))
    closes = closes[np.lexsort((closes, depth[closes] + 1))]  # S's and E's alternate at each depth
    total = np.cumsum(_WEIGHT[symbols])
    lengths = np.empty(len(opens), dtype=np.int64)
    lengths[by_depth] = total[closes] - total[opens[by_depth]]
    return lengths


def decode_connectivity(symbols, n):
    """Faces (len(symbols) + 1, 3) int64 in walk numbers from Edgebreaker ``symbols``.

    Raises ValueError naming the first inconsistency: a symbol outside C L R E S, a walk that
    does not nest, a vertex count other than ``n``, or a symbol its loop cannot take.
    """
    symbols = np.asarray(symbols)
    if not len(symbols) or symbols.min() < 0 or symbols.max() > S:
        raise ValueError("it has no triangle walk or a symbol outside C, L, R, E, S")
    symbols = symbols.astype(np.uint8)
    if np.count_nonzero(symbols == C) != n - 3:
        raise ValueError(f"its triangle walk reaches {np.count_nonzero(symbols == C) + 3} vertices, not {n}")
    split_lengths = iter(_split_lengths(symbols).tolist())
    nodes = 3 + int(np.count_nonzero(symbols == C) + np.count_nonzero(symbols == S))
    vert, after, before = array("q", bytes(8 * nodes)), array("q", bytes(8 * nodes)), array("q", bytes(8 * nodes))
    vert[1], vert[2] = 1, 2
    after[1], after[0], after[2] = 0, 2, 1  # the first loop 1 → 0 → 2 (the first face reversed)
    before[0], before[2], before[1] = 1, 0, 2
    faces = array("q", bytes(24 * (len(symbols) + 1)))
    faces[1], faces[2] = 1, 2
    gate, length, pending, free, reached, t = 2, 3, [], 3, 3, 0  # gate: the loop node of a
    for symbol in symbols.tobytes():
        a = gate
        b = after[a]
        if symbol == C:
            x = free
            free += 1
            vert[x] = reached
            reached += 1
            after[x], before[x], after[a], before[b] = b, a, x, x
            gate, length = x, length + 1
        elif symbol == L or symbol == R:
            if length < 4:
                raise ValueError(f"its triangle walk takes an {SYMBOLS[symbol]} on a loop of {length} vertices")
            if symbol == L:
                x = gate = before[a]
                after[x], before[b] = b, x
            else:
                x = after[b]
                after[a], before[x] = x, a
            length -= 1
        elif symbol == E:
            if length != 3:
                raise ValueError(f"its triangle walk closes a loop of {length} vertices")
            x = before[a]
            if pending:
                gate, length = pending.pop()
        else:
            j = next(split_lengths) - 1  # x is the j-th vertex after b
            if not 2 <= j <= length - 3:
                raise ValueError(f"its triangle walk splits a loop of {length} vertices {j} vertices on")
            if j <= length - 1 - j:
                x = b
                for _ in range(j):
                    x = after[x]
            else:
                x = a
                for _ in range(length - 1 - j):
                    x = before[x]
            twin = free  # x's place on the part walked first: twin → b … → twin
            free += 1
            vert[twin] = vert[x]
            last = before[x]
            after[twin], before[twin], after[last], before[b] = b, last, twin, twin
            after[a], before[x] = x, a  # the other part: a → x …
            pending.append((a, length - j))
            gate, length = twin, j + 1
        t += 3
        faces[t], faces[t + 1], faces[t + 2] = vert[x], vert[a], vert[b]
    return np.frombuffer(faces, dtype=np.int64).reshape(-1, 3).copy()
