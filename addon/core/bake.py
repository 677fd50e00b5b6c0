"""Sparse bake and read-back matrices between a spherical map and an octahedral image.

``B`` (pixels × vertices) holds the barycentric weights of the triangle each pixel's sphere
point falls in; ``R`` (vertices × pixels) holds the bilinear weights of each vertex's unfolded
position. Both depend only on the parameterization, so any layer ``V_k`` bakes as ``B @ V_k``
and reads back as ``R @ image``.
"""

import numpy as np
import scipy.sparse as sp
from scipy.spatial import cKDTree

from .octahedral import check_image_size, pixel_square_coordinates, sphere_to_square, square_to_sphere
from .vector import cross

CONTAINMENT_TOLERANCE = 1e-12
NEAREST = 8  # triangle centres tried per point before the exhaustive fallback
CHUNK = 1 << 16  # points per vectorized batch (bounds memory at large image sizes)


def _weights(normals, tris, Q):
    """Central-projection barycentric weights of points ``Q`` (q, 3) in triangles ``tris`` (q, k).

    ``normals[t, i]`` is the cross product of the two corners other than ``i``, so the raw
    weight ``normals[t, i]·q`` is the triple product of ``q`` with the opposite edge.

    Returns weights (q, k, 3) normalized to sum 1, and a score (q, k): the smallest weight,
    ``-inf`` where ``q`` is on the far side of the sphere.
    """
    raw = np.einsum("qkij,qj->qki", normals[tris], Q)
    total = raw.sum(axis=2)
    with np.errstate(divide="ignore", invalid="ignore"):
        w = raw / total[..., None]
    score = np.where(total > 0, w.min(axis=2), -np.inf)
    return w, score


def locate(S, F, Q):
    """The triangle of a spherical triangulation that contains each query point.

    Each point first tries the triangles with the nearest centres; a point none of them
    contains (next to a very large triangle) is tested against every triangle whose
    circumscribing cap can hold it, so the search is exact for triangles of any size.
    Points on a shared edge or vertex go to the triangle whose smallest weight is largest,
    so every point lands in exactly one triangle.

    Parameters
    ----------
    S : (n, 3) float   unit sphere positions of the vertices
    F : (m, 3) int     triangles
    Q : (k, 3) float   unit query points

    Returns
    -------
    tri : (k,) int64        containing triangle
    weights : (k, 3) float  central-projection barycentric weights (clipped to ≥ 0, sum 1)
    """
    a, b, c = S[F[:, 0]], S[F[:, 1]], S[F[:, 2]]
    normals = np.stack([cross(b, c), cross(c, a), cross(a, b)], axis=1)
    centres = a + b + c
    centres /= np.linalg.norm(centres, axis=1, keepdims=True)
    radius = np.max(np.linalg.norm(np.stack([a, b, c], 1) - centres[:, None], axis=2), axis=1)
    tree = cKDTree(centres)
    k = min(NEAREST, len(F))
    tri = np.empty(len(Q), dtype=np.int64)
    weights = np.empty((len(Q), 3))
    score = np.empty(len(Q))
    for start in range(0, len(Q), CHUNK):
        part = slice(start, start + CHUNK)
        candidates = tree.query(Q[part], k=k)[1].reshape(-1, k)
        w, s = _weights(normals, candidates, Q[part])
        best = np.argmax(s, axis=1)
        rows = np.arange(len(best))
        tri[part], weights[part], score[part] = candidates[rows, best], w[rows, best], s[rows, best]
    for point in np.flatnonzero(score < -CONTAINMENT_TOLERANCE):  # rare: beside a large triangle
        near = np.asarray(tree.query_ball_point(Q[point], float(radius.max()) * (1 + 1e-9) + 1e-12), dtype=np.int64)
        near = near[np.linalg.norm(centres[near] - Q[point], axis=1) <= radius[near] * (1 + 1e-9) + 1e-12]
        if len(near):
            w, s = _weights(normals, near[None, :], Q[point][None, :])
            j = int(np.argmax(s[0]))
            tri[point], weights[point] = near[j], w[0, j]
    weights = np.clip(weights, 0.0, None)
    return tri, weights / weights.sum(axis=1, keepdims=True)


def bake_matrix(S, F, size):
    """Sparse ``B`` with ``image.reshape(size², 3) = B @ V``.

    Parameters
    ----------
    S : (n, 3) float  unit sphere positions
    F : (m, 3) int
    size : int        image side, ``2^k + 1``

    Returns
    -------
    B : (size², n) scipy.sparse.csr_matrix, rows sum to 1.
    """
    check_image_size(size)
    Q = square_to_sphere(pixel_square_coordinates(size))
    tri, weights = locate(np.asarray(S, dtype=np.float64), np.asarray(F, dtype=np.int64), Q)
    rows = np.repeat(np.arange(len(Q)), 3)
    return sp.csr_matrix((weights.ravel(), (rows, np.asarray(F)[tri].ravel())), shape=(len(Q), len(S)))


def readback_matrix(S, size):
    """Sparse ``R`` with ``V ≈ R @ image.reshape(size², 3)``: bilinear at each vertex's unfolded point.

    Returns
    -------
    R : (n, size²) scipy.sparse.csr_matrix, rows sum to 1.
    """
    return readback_matrix_uv(sphere_to_square(S), size)


def readback_matrix_uv(UV, size):
    """Read-back matrix from unfolded square positions ``UV`` (n, 2) directly."""
    check_image_size(size)
    UV = np.clip(np.asarray(UV, dtype=np.float64), -1.0, 1.0)
    g = (UV + 1.0) * 0.5 * (size - 1)  # continuous (col, row)
    cell = np.clip(np.floor(g).astype(np.int64), 0, size - 2)
    f = g - cell
    col, row = cell[:, 0], cell[:, 1]
    fx, fy = f[:, 0], f[:, 1]
    index = np.stack([row * size + col, row * size + col + 1, (row + 1) * size + col, (row + 1) * size + col + 1], 1)
    weight = np.stack([(1 - fx) * (1 - fy), fx * (1 - fy), (1 - fx) * fy, fx * fy], 1)
    rows = np.repeat(np.arange(len(UV)), 4)
    return sp.csr_matrix((weight.ravel(), (rows, index.ravel())), shape=(len(UV), size * size))
