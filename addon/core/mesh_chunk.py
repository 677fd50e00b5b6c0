"""The ``MESH`` chunk: connectivity and each vertex's unfolded square position, compactly.

Vertex indices keep the input's order (decoders must give vertices back as they came); faces
may come back in another order and rotated, with their orientation kept. A closed genus-0 mesh
(every sequence's, and most self-contained streams') goes as Edgebreaker symbols
(``core/edgebreaker.py``, format version 7) plus the walk's vertex order as index differences
(cactus 21.0 → 9.4 KB, elastic cow 7.7 → 3.3 KB) or, up to 2¹⁴ vertices where smaller, as its
Lehmer number (``core/permutation.py``, version 11: the cactus's random order 8.0 → 7.2 KB). Other meshes use the fan coder, which renumbers
vertices along a traversal that keeps neighbours close (reverse Cuthill–McKee) when that is
cheaper than the input order, sends the traversal as index differences, rotates every face to
start at its smallest index, sorts the faces and then walks the faces sharing a first corner
along its fan, and sends the first corners' differences and the other corners' offsets from the
first, with a second-corner offset of 0 meaning "the previous face's third corner" (half the
faces). The encoder keeps the smallest. Positions are ``bits``-bit ``(u, v)``, sent either as
differences along the same traversal or, usually cheaper (cactus 13.5 → 9.2 KB), as residuals
of a prediction across breadth-first levels of the mesh: a vertex of level ``L ≥ 2`` is
predicted by ``2·p₁ − p₂``, with ``p₁`` the rounded mean of its level ``L − 1`` neighbours and
``p₂`` the rounded mean of their ``p₁`` (one edge of linear extrapolation), in integers so every
decoder gets the same values. Each part is zigzag varints packed with raw LZMA2.
"""

import math
import struct

import numpy as np
from scipy.sparse.csgraph import reverse_cuthill_mckee

from . import edgebreaker, huffman, permutation, varint
from .owv_stream import VERSION, OwvError, Reader
from .topology import graph_levels, vertex_adjacency

UV_BITS = 12  # single-mesh streams: 1/16 pixel at 257², where the encoder measures at the exact positions
SUBPIXEL_BITS = 2  # sequence streams: a quarter pixel, the image side's bits + 2 (see uv_bits_for)
# vertex order kinds: Edgebreaker from version 7; 3 (version 11) is its walk with the order as a Lehmer number
# and 4 (version 17) its walk with the order predicted from each vertex's neighbours walked before it
_IDENTITY, _TRAVERSAL, _EDGEBREAKER, _LEHMER_WALK, _NEIGHBOUR_WALK = 0, 1, 2, 3, 4
_NEIGHBOUR_CHOICES = 16  # a vertex's index is one of 16 neighbour indices ± 1, or an escape (symbol 16)
_LEHMER_VERSION = 11
# Edgebreaker symbol codings from version 17 (a kind byte first; before: LZMA varints alone)
_SYMBOLS_LZMA, _SYMBOLS_HUFFMAN = 0, 1
_CODED_SYMBOLS = 17
_SYMBOL_GROUP = 3  # symbols per Huffman symbol: 5³ = 125 of them
# The walk's bound since format version 7, which readers keep. Its decoder is array operations
# (a 655k-vertex icosphere: 0.2 s, 103 MiB at peak) but its encoder one Python step per
# triangle; larger meshes keep the fan coder.
MAX_WALKED_VERTICES = 1 << 19
_STEPS, _LEVELS, _NO_POSITIONS = 0, 1, 2  # position kinds (none: version 8 sequence streams without image layers)
NO_POSITIONS = struct.pack("<B", _NO_POSITIONS)


def max_levels(n):
    """Breadth-first levels a decoder walks one by one at most (a long strip would be a loop
    over vertices): thin shapes past it send their positions as traversal steps instead."""
    return 1000 + 8 * math.isqrt(n)


def uv_bits_for(size):
    """Bits per unfolded coordinate that resolve a quarter of a pixel of a ``size``² image.

    For encoders whose read-back uses the decoded positions (sequence streams): finer positions
    cost more than the per-vertex residuals they save (cactus at 129², 12 → 9 bits: 3.48 → 3.17
    bpvf at Draco 8-bit's psnr; 8 bits: 3.13, but 4.88 → 4.92 at 10-bit's).
    """
    return max(size - 2, 1).bit_length() + SUBPIXEL_BITS


def _pack(values):
    blob = varint.pack(varint.encode(varint.zigzag(np.asarray(values, dtype=np.int64).ravel())))
    return struct.pack("<I", len(blob)) + blob


def _unpack(reader, count):
    try:
        return varint.unzigzag(varint.decode(varint.unpack(reader.blob(), varint.MAX_BYTES * count), count))
    except ValueError as error:
        raise OwvError(f"mesh chunk: {error}") from None


def _traversal(n, F):
    return reverse_cuthill_mckee(vertex_adjacency(n, F), symmetric_mode=True).astype(np.int64)


def canonical_faces(F):
    """Faces rotated to start at their smallest index (orientation kept), sorted."""
    start = np.argmin(F, axis=1)
    rotated = np.stack([F[np.arange(len(F)), (start + i) % 3] for i in range(3)], axis=1)
    return rotated[np.lexsort((rotated[:, 2], rotated[:, 1], rotated[:, 0]))]


class _LevelPredictor:
    """Breadth-first levels from the traversal's first vertex, and each vertex's links to its
    neighbours one level down, grouped by vertex in level order; unreachable vertices are
    level 0 (predicted by 0, as the first vertex is)."""

    def __init__(self, n, F, root):
        graph = vertex_adjacency(n, F)
        self.level = graph_levels(graph, root)
        self.by_level = np.argsort(self.level, kind="stable")
        self.level_ends = np.searchsorted(self.level[self.by_level], np.arange(self.level.max(initial=0) + 1), "right")
        i, j = np.repeat(np.arange(n), np.diff(graph.indptr)), graph.indices  # each edge once per direction
        down = self.level[j] == self.level[i] - 1
        rank = np.empty(n, dtype=np.int64)
        rank[self.by_level] = np.arange(n)
        grouped = np.argsort(rank[i[down]], kind="stable")
        self.below = j[down][grouped]  # the links, vertex by vertex in level order
        self.count = np.bincount(i[down], minlength=n)
        self.link_ptr = np.concatenate([[0], np.cumsum(self.count[self.by_level])])  # per level-order position

    @staticmethod
    def _mean(total, count):
        """Rounded integer means (k, 2) of sums ``total`` over ``count`` (k,) ≥ 1 values."""
        c = count[:, None]
        return (2 * total + c) // (2 * c)

    def _predict(self, start, end, q, p1):
        """Predictions (k, 2) of the level-order positions ``start:end`` (one level ≥ 1, or all
        vertices of levels ≥ 1) from ``q`` one level down; fills their ``p1``."""
        rows = self.by_level[start:end]
        first, last = self.link_ptr[start], self.link_ptr[end]
        offsets = self.link_ptr[start:end] - first
        links = self.below[first:last]
        count = self.count[rows]
        p1[rows] = self._mean(np.add.reduceat(q[links], offsets, axis=0), count)
        p2 = self._mean(np.add.reduceat(p1[links], offsets, axis=0), count)
        return np.where((self.level[rows] >= 2)[:, None], 2 * p1[rows] - p2, p1[rows])

    def residuals(self, q):
        """``q`` (n, 2) minus its prediction, every vertex at once (the encoder knows them all)."""
        residuals, start = q.copy(), self.level_ends[0]  # level 0 is predicted by 0
        if start < len(q):  # one call: it fills every p₁ before any p₂ reads them
            residuals[self.by_level[start:]] -= self._predict(start, len(q), q, np.zeros_like(q))
        return residuals

    def positions(self, residuals):
        """Inverse of :meth:`residuals`, level by level (each needs the one below decoded)."""
        q, p1 = residuals.copy(), np.zeros_like(residuals)
        for start, end in zip(self.level_ends[:-1], self.level_ends[1:]):
            rows = self.by_level[start:end]
            q[rows] += self._predict(start, end, q, p1)
        return q


def fan_chains(faces, n):
    """``faces`` (m, 3) from :func:`canonical_faces` reordered so that faces around a shared
    first corner follow each other along its fan, and a mask (m,) of the faces whose second
    corner is the previous face's third. Faces whose ``(a, b)`` or ``(a, c)`` repeat (never on
    an oriented manifold) come back in sorted order with no face continuing another."""
    m = len(faces)
    a, b, c = faces.T
    key_b, key_c = a * n + b, a * n + c  # sorted and, when unique, strictly increasing
    if m == 0 or (np.diff(key_b) <= 0).any() or len(np.unique(key_c)) < m:
        return faces, np.zeros(m, dtype=bool)
    at = np.minimum(np.searchsorted(key_b, key_c), m - 1)
    successor = np.where(key_b[at] == key_c, at, -1)
    predecessor = np.full(m, -1)
    linked = successor >= 0
    predecessor[successor[linked]] = np.flatnonzero(linked)
    # a corner whose every face follows another (its fan closes): cut the loop at its first face
    opens = np.bincount(a[predecessor < 0], minlength=n)
    first = np.r_[True, a[1:] != a[:-1]]
    predecessor[first & (opens[a] == 0)] = -1
    head = np.where(predecessor < 0, np.arange(m), predecessor)
    depth = (predecessor >= 0).astype(np.int64)
    for _ in range(m.bit_length()):  # pointer jumping: log2(longest fan) rounds
        if (head == head[head]).all():
            break
        depth += depth[head]
        head = head[head]
    if (predecessor[head] >= 0).any():  # a loop left over: a corner with two fans
        return faces, np.zeros(m, dtype=bool)
    order = np.lexsort((depth, head))
    return faces[order], depth[order] > 0


def _walk(order):
    return _pack(np.diff(order, prepend=0))


def _connectivity(kind, order, F):
    rank = np.empty(len(order), dtype=np.int64)
    rank[order] = np.arange(len(order))
    faces, follows = fan_chains(canonical_faces(rank[F]), len(order))
    first = np.diff(faces[:, 0], prepend=0)
    second = np.where(follows, 0, faces[:, 1] - faces[:, 0])  # 0: the previous face's third corner
    walk = _walk(order) if kind == _TRAVERSAL else b""
    return struct.pack("<B", kind) + walk + _pack(first) + _pack(second) + _pack(faces[:, 2] - faces[:, 0])


def _edgebreaker(F, n):
    """``(order, connectivity)`` of the Edgebreaker kind, or None when ``F`` is not a closed
    genus-0 mesh over every vertex, is too large to walk, or (defensively) would decode to other faces."""
    walked = edgebreaker.encode_connectivity(F, n) if n <= MAX_WALKED_VERTICES else None
    if walked is None:
        return None
    symbols, order = walked
    faces = order[edgebreaker.decode_connectivity(symbols, n)]
    if not np.array_equal(canonical_faces(faces), canonical_faces(F)):
        return None
    differences = struct.pack("<B", _EDGEBREAKER) + _walk(order)
    differences = min(differences, struct.pack("<B", _NEIGHBOUR_WALK) + _pack_neighbour_order(
        order, edgebreaker.decode_connectivity(symbols, n)), key=len)
    if n <= permutation.MAX_VALUES:  # a random file order: its Lehmer number is the least any coder needs
        lehmer = permutation.pack(order)
        differences = min(differences, struct.pack("<BI", _LEHMER_WALK, len(lehmer)) + lehmer, key=len)
    return order, differences + _pack_symbols(symbols)


def _pack_symbols(symbols):
    """Edgebreaker symbols (k,) in 0…4 as a kind byte and the smaller of their LZMA varints
    and a canonical Huffman code of consecutive threes (a trailing group padded with zeros):
    63 bytes of 4-bit code lengths, the codes' length (u32) and the codes. The symbols follow
    each other closely (the elastic cow's 5,803: 1,007 bytes of order-0 entropy, 805 of
    order 1), which LZMA's matches catch on some meshes (cactus: 1,318 bytes, Huffman about 1,370)
    and not on others (cow: 1,080 bytes, Huffman 926)."""
    groups = np.zeros(-(-len(symbols) // _SYMBOL_GROUP) * _SYMBOL_GROUP, dtype=np.int64)
    groups[:len(symbols)] = symbols
    groups = groups.reshape(-1, _SYMBOL_GROUP) @ 5 ** np.arange(_SYMBOL_GROUP - 1, -1, -1)
    lengths = huffman.code_lengths(np.bincount(groups, minlength=5 ** _SYMBOL_GROUP))
    _, codes = huffman.encode(groups, lengths)
    coded = (struct.pack("<B", _SYMBOLS_HUFFMAN) + huffman.pack_lengths(lengths) + struct.pack("<I", len(codes))
             + codes)
    return min(struct.pack("<B", _SYMBOLS_LZMA) + _pack(symbols), coded, key=len)


def _unpack_symbols(r, count, version):
    """``count`` Edgebreaker symbols from :func:`_pack_symbols` (before version 17: LZMA varints)."""
    kind = r.unpack("<B")[0] if version >= _CODED_SYMBOLS else _SYMBOLS_LZMA
    if kind == _SYMBOLS_LZMA:
        return _unpack(r, count)
    if kind != _SYMBOLS_HUFFMAN:
        raise OwvError(f"mesh chunk has an unknown Edgebreaker symbol coding {kind}")
    lengths = huffman.unpack_lengths(r.take((5 ** _SYMBOL_GROUP + 1) // 2))
    if lengths[-1]:
        raise OwvError("mesh chunk gives a code to an Edgebreaker symbol group past 124")
    try:
        groups = huffman.decode(r.blob(), None, -(-count // _SYMBOL_GROUP), lengths)
    except ValueError as error:
        raise OwvError(f"mesh chunk: {error}") from None
    symbols = (groups[:, None] // 5 ** np.arange(_SYMBOL_GROUP - 1, -1, -1) % 5).ravel()
    if symbols[count:].any():
        raise OwvError("mesh chunk pads its Edgebreaker symbols with something other than zeros")
    return symbols[:count]


def _earlier_neighbours(n, walked):
    """Each vertex's neighbours walked before it, over faces ``walked`` (m, 3) in walk numbers:
    ``(vertex, neighbour)`` (e,) each, by vertex then neighbour, and where each vertex's start (n + 1,)."""
    edges = np.concatenate([walked[:, [0, 1]], walked[:, [1, 2]], walked[:, [2, 0]]])
    edges = np.sort(edges, axis=1)[:, ::-1]  # (later, earlier)
    edges = np.unique(edges, axis=0)  # sorted by the later vertex, then the earlier
    return edges[:, 0], edges[:, 1], np.searchsorted(edges[:, 0], np.arange(n + 1))


def _pack_neighbour_order(order, walked):
    """The walk's vertex ``order`` (n,) (walk number → input index) told vertex by vertex as a
    choice among its neighbours walked before it (``walked``: the faces in walk numbers): choice
    ``2s`` is the input index one past the ``s``-th one's, ``2s + 1`` one before it; where none
    fits, an escape and the difference to the index of the vertex walked just before. Layout: 9
    bytes of 4-bit code lengths, the choices' canonical Huffman codes (u32 length, then the
    codes), the escapes' differences (:func:`_pack`). In a file order that follows the surface
    most indices are one off a neighbour's (the elastic cow's: 1,964 bytes against 2,066 as
    differences)."""
    vertex, neighbour, _ = _earlier_neighbours(len(order), walked)
    slot = np.arange(len(vertex)) - np.searchsorted(vertex, vertex)
    candidate = np.where(order[vertex] == order[neighbour] + 1, 2 * slot,
                         np.where(order[vertex] == order[neighbour] - 1, 2 * slot + 1, _NEIGHBOUR_CHOICES))
    choices = np.full(len(order), _NEIGHBOUR_CHOICES, dtype=np.int64)
    np.minimum.at(choices, vertex, np.minimum(candidate, _NEIGHBOUR_CHOICES))
    escaped = np.flatnonzero(choices == _NEIGHBOUR_CHOICES)
    lengths = huffman.code_lengths(np.bincount(choices, minlength=_NEIGHBOUR_CHOICES + 1))
    _, codes = huffman.encode(choices, lengths)
    steps = order[escaped] - np.where(escaped > 0, order[escaped - 1], 0)
    return huffman.pack_lengths(lengths) + struct.pack("<I", len(codes)) + codes + _pack(steps)


def _unpack_neighbour_order(r, n):
    """``(choices (n,), the escapes' differences)`` of :func:`_pack_neighbour_order`, read before the faces."""
    lengths = huffman.unpack_lengths(r.take((_NEIGHBOUR_CHOICES + 2) // 2))
    if lengths[-1]:
        raise OwvError("mesh chunk gives a code to a neighbour choice past the escape")
    try:
        choices = huffman.decode(r.blob(), None, n, lengths)
    except ValueError as error:
        raise OwvError(f"mesh chunk: {error}") from None
    return choices, _unpack(r, int(np.count_nonzero(choices == _NEIGHBOUR_CHOICES)))


def _neighbour_order(choices, steps, walked):
    """The vertex order (n,) from :func:`_unpack_neighbour_order`'s parts and the walked faces:
    each index is another's plus a step, the other walked earlier, so pointer doubling resolves
    them all in log₂ n rounds."""
    n = len(choices)
    vertex, neighbour, start = _earlier_neighbours(n, walked)
    escaped = choices == _NEIGHBOUR_CHOICES
    slot = np.where(escaped, 0, choices // 2)
    if (slot >= np.diff(start))[~escaped].any():
        raise OwvError("mesh chunk's vertex order chooses a neighbour a vertex does not have")
    reference = np.where(escaped, np.arange(n) - 1, neighbour[np.minimum(start[:-1] + slot, len(neighbour) - 1)])
    reference[0] = n  # the first vertex's index is its step from 0 (a vertex n stands for 0)
    value = np.zeros(n + 1, dtype=np.int64)
    value[:n][escaped] = steps
    value[:n][~escaped] = np.where(choices[~escaped] % 2, -1, 1)
    pointer = np.append(reference, n)
    while (pointer[:n] != n).any():  # value[i] sums the steps along i's references so far
        value = value + value[pointer]
        pointer = pointer[pointer]
    return value[:n]


def _positions(order, F, q):
    steps = np.diff(q[order], axis=0, prepend=np.zeros((1, 2), dtype=np.int64))
    positions = struct.pack("<B", _STEPS) + _pack(steps[:, 0]) + _pack(steps[:, 1])
    if len(order):
        predictor = _LevelPredictor(len(order), F, order[0])
        if predictor.level.max() <= max_levels(len(order)):
            residuals = predictor.residuals(q)[order]
            positions = min(positions, struct.pack("<B", _LEVELS) + _pack(residuals[:, 0]) + _pack(residuals[:, 1]),
                            key=len)
    return positions


def encode_mesh_parts(F, UV, bits=UV_BITS):
    """The payload for ``F`` (m, 3) over ``len(UV)`` vertices with square positions ``UV`` (n, 2)
    quantized to ``bits`` (1–16) per coordinate, as ``(connectivity, positions)``: the smallest
    of the Edgebreaker and fan codings, positions following each one's vertex order.
    ``connectivity + positions`` is the chunk; ``connectivity + NO_POSITIONS`` sends the same
    faces alone (a sequence stream none of whose layers has an image part)."""
    F = np.asarray(F, dtype=np.int64)
    n = len(UV)
    if len(F) > 2 * n:
        raise ValueError(f"{len(F)} faces over {n} vertices: a genus-0 surface has fewer than 2 per vertex")
    if not 1 <= bits <= 16:
        raise ValueError(f"unfolded positions take 1 to 16 bits per coordinate, not {bits}")
    q = np.rint((np.clip(UV, -1, 1) + 1) * 0.5 * (2 ** bits - 1)).astype(np.int64)
    identity = np.arange(n)
    candidates = [(identity, _connectivity(_IDENTITY, identity, F))]
    if len(F):
        traversal = _traversal(n, F)
        candidates.append((traversal, _connectivity(_TRAVERSAL, traversal, F)))
        walked = _edgebreaker(F, n)
        if walked is not None:
            candidates.append(walked)
    connectivity, positions = min(((connectivity, _positions(order, F, q)) for order, connectivity in candidates),
                                  key=lambda parts: len(parts[0]) + len(parts[1]))
    return struct.pack("<IIB", n, len(F), bits) + connectivity, positions


def encode_mesh(F, UV, bits=UV_BITS):
    """The ``MESH`` payload of :func:`encode_mesh_parts`, positions included."""
    connectivity, positions = encode_mesh_parts(F, UV, bits)
    return connectivity + positions


def _fan_faces(r, n, m):
    """Faces (m, 3) in rank indices from the fan coder's three blobs."""
    first = np.cumsum(_unpack(r, m))
    second, third = _unpack(r, m), first + _unpack(r, m)
    follows = second == 0
    if m and (follows[0] or (first[1:][follows[1:]] != first[:-1][follows[1:]]).any()):
        raise OwvError("mesh chunk has a face continuing a fan it does not share a corner with")
    second = np.where(follows, np.roll(third, 1), first + second)
    faces = np.stack([first, second, third], axis=1)
    if m and (faces.min() < 0 or faces.max() >= n):
        raise OwvError("mesh chunk has face indices out of range")
    if m and ((faces[:, 0] == faces[:, 1]) | (faces[:, 1] == faces[:, 2]) | (faces[:, 2] == faces[:, 0])).any():
        raise OwvError("mesh chunk has faces that repeat a vertex")
    return faces


def _walked_faces(r, n, m, version):
    """Faces (m, 3) in walk numbers from Edgebreaker symbols (m − 1 of them: closed genus 0 has
    m = 2n − 4)."""
    if n < 4 or m != 2 * n - 4 or n > MAX_WALKED_VERTICES:
        raise OwvError(f"mesh chunk sends {m} faces over {n} vertices as a triangle walk, which needs a "
                       f"closed genus-0 mesh (2n − 4 faces) of at most {MAX_WALKED_VERTICES:,} vertices")
    symbols = _unpack_symbols(r, m - 1, version)
    try:
        return edgebreaker.decode_connectivity(symbols, n)
    except ValueError as error:
        raise OwvError(f"mesh chunk: {error}") from None


def decode_mesh(payload, vertices, version=VERSION, positions_optional=False):
    """``(F, UV)`` from a payload of a format ``version`` stream, every field checked against the
    expected vertex count; ``UV`` is None for a chunk without positions, which only a caller
    with ``positions_optional`` (a sequence decoder) accepts."""
    r = Reader(payload, "mesh")
    n, m, bits = r.unpack("<IIB")
    if n != vertices or m > 2 * n or not 1 <= bits <= 16:  # genus 0, open or closed: m ≤ 2n − 4
        raise OwvError(f"mesh chunk claims {n} vertices, {m} faces and {bits}-bit positions "
                       f"(the header says {vertices} vertices; at most 2 faces per vertex)")
    (kind,) = r.unpack("<B")
    if kind == _IDENTITY:
        order = np.arange(n)
    elif kind == _TRAVERSAL or (kind == _EDGEBREAKER and version >= 7):
        order = np.cumsum(_unpack(r, n))
        if n and (order.min() < 0 or order.max() >= n or np.bincount(order, minlength=n).max() != 1):
            raise OwvError("mesh chunk's vertex traversal is not a permutation")
    elif kind == _LEHMER_WALK and version >= _LEHMER_VERSION:
        try:
            order = permutation.unpack(r.blob(), n)
        except ValueError as error:
            raise OwvError(f"mesh chunk's vertex order: {error}") from None
    elif kind == _NEIGHBOUR_WALK and version >= _CODED_SYMBOLS:
        neighbour_order = _unpack_neighbour_order(r, n)
    else:
        raise OwvError(f"mesh chunk has an unknown vertex order kind {kind} (for a version {version} stream)")
    walked = kind in (_EDGEBREAKER, _LEHMER_WALK, _NEIGHBOUR_WALK)
    faces = _walked_faces(r, n, m, version) if walked else _fan_faces(r, n, m)
    if kind == _NEIGHBOUR_WALK:
        order = _neighbour_order(*neighbour_order, faces)
        if order.min() < 0 or order.max() >= n or np.bincount(order, minlength=n).max() != 1:
            raise OwvError("mesh chunk's vertex order is not a permutation")
    F = order[faces]
    (positions,) = r.unpack("<B")
    q = np.empty((n, 2), dtype=np.int64)
    if positions == _NO_POSITIONS and version >= 8 and positions_optional:
        if r.offset != len(payload):
            raise OwvError(f"mesh chunk has {len(payload) - r.offset} trailing bytes")
        return F, None
    if positions == _STEPS:
        q[order] = np.stack([np.cumsum(_unpack(r, n)), np.cumsum(_unpack(r, n))], axis=1)
    elif positions == _LEVELS and n:
        q[order] = np.stack([_unpack(r, n), _unpack(r, n)], axis=1)
        if np.abs(q).max() >= 2 ** (bits + 2):  # residuals of in-range positions stay within 2^(bits+2)
            raise OwvError("mesh chunk has position residuals out of range")
        predictor = _LevelPredictor(n, F, order[0])
        if predictor.level.max() > max_levels(n):
            raise OwvError(f"mesh chunk's positions need {predictor.level.max()} breadth-first levels "
                           f"(at most {max_levels(n)} for {n} vertices)")
        q = predictor.positions(q)
    else:
        raise OwvError("mesh chunk sends no vertex positions, which this stream needs" if positions == _NO_POSITIONS
                       and version >= 8 else f"mesh chunk has an unknown position kind {positions}")
    if n and (q.min() < 0 or q.max() >= 2 ** bits):
        raise OwvError("mesh chunk has vertex positions outside the square")
    if r.offset != len(payload):
        raise OwvError(f"mesh chunk has {len(payload) - r.offset} trailing bytes")
    return F, q / (2 ** bits - 1) * 2.0 - 1.0
