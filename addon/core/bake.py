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

CONTAINMENT_TOLERANCE = 1e-12


def _central_barycentrics(S, F, tri, Q):
    """Weights ``w`` with ``Σw = 1`` and ``Q ∥ Σ w_k S[F[tri, k]]`` (central projection)."""
    M = np.transpose(S[F[tri]], (0, 2, 1))  # columns are the corners
    w = np.linalg.solve(M, Q[..., None])[..., 0]
    return w / w.sum(axis=1, keepdims=True), w.sum(axis=1)


def locate(S, F, Q):
    """The triangle of a spherical triangulation that contains each query point.

    Candidates come from each triangle's circumscribing cap, so the search is exact for
    triangles of any size. Points on a shared edge or vertex go to the triangle whose
    smallest weight is largest, so every point lands in exactly one triangle.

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
    corners = S[F]
    centres = corners.sum(axis=1)
    centres /= np.linalg.norm(centres, axis=1, keepdims=True)
    radius = np.linalg.norm(corners - centres[:, None, :], axis=2).max(axis=1) * (1 + 1e-9) + 1e-12
    tree = cKDTree(Q)
    hits = tree.query_ball_point(centres, radius, return_sorted=False)
    lengths = np.fromiter((len(h) for h in hits), dtype=np.int64, count=len(hits))
    points = np.fromiter((p for h in hits for p in h), dtype=np.int64, count=int(lengths.sum()))
    tris = np.repeat(np.arange(len(F)), lengths)
    w, scale = _central_barycentrics(S, F, tris, Q[points])
    score = np.where(scale > 0, w.min(axis=1), -np.inf)
    # Best candidate per point: sort by (point, -score) and keep the first of each point.
    order = np.lexsort((-score, points))
    first = np.ones(len(order), dtype=bool)
    first[1:] = points[order][1:] != points[order][:-1]
    best = order[first]
    tri = np.full(len(Q), -1, dtype=np.int64)
    weights = np.zeros((len(Q), 3))
    tri[points[best]] = tris[best]
    weights[points[best]] = w[best]
    missing = np.flatnonzero(tri < 0)
    if len(missing):  # only possible for a map that does not cover the sphere
        nearest = cKDTree(centres).query(Q[missing])[1]
        tri[missing] = nearest
        weights[missing] = _central_barycentrics(S, F, nearest, Q[missing])[0]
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
    check_image_size(size)
    UV = sphere_to_square(S)
    g = (UV + 1.0) * 0.5 * (size - 1)  # continuous (col, row)
    cell = np.clip(np.floor(g).astype(np.int64), 0, size - 2)
    f = g - cell
    col, row = cell[:, 0], cell[:, 1]
    fx, fy = f[:, 0], f[:, 1]
    index = np.stack([row * size + col, row * size + col + 1, (row + 1) * size + col, (row + 1) * size + col + 1], 1)
    weight = np.stack([(1 - fx) * (1 - fy), fx * (1 - fy), (1 - fx) * fy, fx * fy], 1)
    rows = np.repeat(np.arange(len(S)), 4)
    return sp.csr_matrix((weight.ravel(), (rows, index.ravel())), shape=(len(S), size * size))
