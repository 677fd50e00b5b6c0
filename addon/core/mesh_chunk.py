"""The ``MESH`` chunk: connectivity and each vertex's unfolded square position, compactly.

Vertex indices keep the input's order (decoders must give vertices back as they came); faces
may come back in another order and rotated, with their orientation kept. The coder renumbers
vertices along a traversal that keeps neighbours close (reverse Cuthill–McKee) when that is
cheaper than the input order, sends the traversal as index differences, rotates every face
to start at its smallest index, sorts the faces, and sends the first corners' differences
and the other corners' offsets from the first. Positions go as 12-bit ``(u, v)`` differences
along the same traversal. Each part is zigzag varints packed with raw LZMA2.
"""

import struct

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import reverse_cuthill_mckee

from . import varint
from .owv_stream import OwvError, Reader

UV_BITS = 12
_IDENTITY, _TRAVERSAL = 0, 1


def _pack(values):
    blob = varint.pack(varint.encode(varint.zigzag(np.asarray(values, dtype=np.int64).ravel())))
    return struct.pack("<I", len(blob)) + blob


def _unpack(reader, count):
    try:
        return varint.unzigzag(varint.decode(varint.unpack(reader.blob(), varint.MAX_BYTES * count), count))
    except ValueError as error:
        raise OwvError(f"mesh chunk: {error}") from None


def _traversal(n, F):
    E = np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]])
    graph = sp.csr_matrix((np.ones(len(E)), (E[:, 0], E[:, 1])), shape=(n, n))
    return reverse_cuthill_mckee((graph + graph.T).tocsr(), symmetric_mode=True).astype(np.int64)


def canonical_faces(F):
    """Faces rotated to start at their smallest index (orientation kept), sorted."""
    start = np.argmin(F, axis=1)
    rotated = np.stack([F[np.arange(len(F)), (start + i) % 3] for i in range(3)], axis=1)
    return rotated[np.lexsort((rotated[:, 2], rotated[:, 1], rotated[:, 0]))]


def _body(order, F, q):
    rank = np.empty(len(order), dtype=np.int64)
    rank[order] = np.arange(len(order))
    faces = canonical_faces(rank[F])
    first = np.diff(faces[:, 0], prepend=0)
    steps = np.diff(q[order], axis=0, prepend=np.zeros((1, 2), dtype=np.int64))
    return (_pack(first) + _pack(faces[:, 1] - faces[:, 0]) + _pack(faces[:, 2] - faces[:, 0])
            + _pack(steps[:, 0]) + _pack(steps[:, 1]))


def encode_mesh(F, UV):
    """Payload for ``F`` (m, 3) over ``len(UV)`` vertices with square positions ``UV`` (n, 2)."""
    F = np.asarray(F, dtype=np.int64)
    n = len(UV)
    if len(F) > 2 * n:
        raise ValueError(f"{len(F)} faces over {n} vertices: a genus-0 surface has fewer than 2 per vertex")
    q = np.rint((np.clip(UV, -1, 1) + 1) * 0.5 * (2 ** UV_BITS - 1)).astype(np.int64)
    identity = np.arange(n)
    best = struct.pack("<B", _IDENTITY) + _body(identity, F, q)
    if len(F):
        order = _traversal(n, F)
        walked = struct.pack("<B", _TRAVERSAL) + _pack(np.diff(order, prepend=0)) + _body(order, F, q)
        best = min(best, walked, key=len)
    return struct.pack("<IIB", n, len(F), UV_BITS) + best


def decode_mesh(payload, vertices):
    """``(F, UV)`` from a payload, every field checked against the expected vertex count."""
    r = Reader(payload, "mesh")
    n, m, bits = r.unpack("<IIB")
    if n != vertices or m > 2 * n or not 1 <= bits <= 16:  # genus 0, open or closed: m ≤ 2n − 4
        raise OwvError(f"mesh chunk claims {n} vertices, {m} faces and {bits}-bit positions "
                       f"(the header says {vertices} vertices; at most 2 faces per vertex)")
    (kind,) = r.unpack("<B")
    if kind == _IDENTITY:
        order = np.arange(n)
    elif kind == _TRAVERSAL:
        order = np.cumsum(_unpack(r, n))
        if n and (order.min() < 0 or order.max() >= n or np.bincount(order, minlength=n).max() != 1):
            raise OwvError("mesh chunk's vertex traversal is not a permutation")
    else:
        raise OwvError(f"mesh chunk has an unknown vertex order kind {kind}")
    first = np.cumsum(_unpack(r, m))
    faces = np.stack([first, first + _unpack(r, m), first + _unpack(r, m)], axis=1)
    if m and (faces.min() < 0 or faces.max() >= n):
        raise OwvError("mesh chunk has face indices out of range")
    if m and ((faces[:, 0] == faces[:, 1]) | (faces[:, 1] == faces[:, 2]) | (faces[:, 2] == faces[:, 0])).any():
        raise OwvError("mesh chunk has faces that repeat a vertex")
    q = np.empty((n, 2), dtype=np.int64)
    q[order] = np.stack([np.cumsum(_unpack(r, n)), np.cumsum(_unpack(r, n))], axis=1)
    if n and (q.min() < 0 or q.max() >= 2 ** bits):
        raise OwvError("mesh chunk has vertex positions outside the square")
    if r.offset != len(payload):
        raise OwvError(f"mesh chunk has {len(payload) - r.offset} trailing bytes")
    return order[faces], q / (2 ** bits - 1) * 2.0 - 1.0
