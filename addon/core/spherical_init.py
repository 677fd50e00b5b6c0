"""Bijective initial spherical embeddings: Tutte in the plane, then inverse stereographic.

One face is removed and pinned to a triangle; the rest is solved as a Tutte embedding with
positive, row-normalized edge weights (convex combination maps are bijective), then lifted
to the sphere. Optionally the edge weights are re-solved a few times, each multiplied by a
power of the local area ratio, so that regions the map crowds expand (area equalization).
"""

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.optimize import minimize_scalar

from .sphere_quality import spherical_triangle_areas
from .topology import edge_table
from .vector import cross


@dataclass
class InitReport:
    removed_face: int
    reweightings: int
    log_area_spread: float  # Σ share_t · (log area ratio_t)², 0 for an area-preserving map
    flips: int


def inverse_stereographic(X, scale):
    """Plane points ``X`` (n, 2) scaled by ``scale`` → unit sphere (n, 3); infinity is +z."""
    X = np.asarray(X) * scale
    r2 = np.sum(X * X, axis=1)
    return np.column_stack([2 * X[:, 0], 2 * X[:, 1], r2 - 1]) / (r2 + 1)[:, None]


def _log_area_spread(S, F, share):
    """``(Σ share·log²(ratio), log ratio per face)`` with ratio = spherical / mesh area share."""
    areas = spherical_triangle_areas(S, F) / (4 * np.pi)
    log_ratio = np.log(np.clip(areas, 1e-300, None) / share)
    return float(np.sum(share * log_ratio * log_ratio)), log_ratio


class _TutteSolver:
    """Tutte embedding of the mesh minus one face, for any positive edge weights."""

    def __init__(self, F, n, removed):
        self.n = n
        self.pinned = np.asarray(F[removed], dtype=np.int64)
        self.free = np.setdiff1d(np.arange(n), self.pinned)
        angles = np.array([0.0, 2 * np.pi / 3, 4 * np.pi / 3])
        self.pinned_xy = np.column_stack([np.cos(angles), np.sin(angles)])
        self.table = edge_table(F)

    def solve(self, weights):
        e0, e1 = self.table.edges[:, 0], self.table.edges[:, 1]
        W = sp.csr_matrix((np.r_[weights, weights], (np.r_[e0, e1], np.r_[e1, e0])), shape=(self.n, self.n))
        L = (sp.diags(np.asarray(W.sum(axis=1)).ravel()) - W).tocsr()
        L_free = L[self.free][:, self.free].tocsc()
        rhs = -(L[self.free][:, self.pinned] @ self.pinned_xy)
        X = np.empty((self.n, 2))
        X[self.pinned] = self.pinned_xy
        X[self.free] = spla.splu(L_free).solve(rhs)
        return X


def initial_embedding(V, F, reweightings=0, gamma=0.25):
    """A bijective map of a closed genus-0 mesh onto the unit sphere.

    Parameters
    ----------
    V : (n, 3) float
    F : (m, 3) int
    reweightings : int
        Area-equalizing re-solves (0 gives the plain Tutte + stereographic map).
    gamma : float
        Exponent of the area ratio applied to the edge weights per re-solve.

    Returns
    -------
    S : (n, 3) float64 unit vectors, report : InitReport
    """
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64)
    n = len(V)
    area = 0.5 * np.linalg.norm(cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]]), axis=1)
    share = area / area.sum()
    removed = int(np.argmax(area))
    solver = _TutteSolver(F, n, removed)

    def lift(X):
        """Best stereographic scale (a Möbius dilation) for the planar embedding ``X``."""
        result = minimize_scalar(lambda t: _log_area_spread(inverse_stereographic(X, np.exp(t)), F, share)[0],
                                 bounds=(-3.0, 12.0), method="bounded", options={"xatol": 1e-2})
        S = inverse_stereographic(X, np.exp(result.x))
        return S, *_log_area_spread(S, F, share)

    weights = np.ones(len(solver.table.edges))
    S, spread, log_ratio = lift(solver.solve(weights))
    flips = _flips(S, F)
    # Best bijective map so far (None until one is found: very crowded plain Tutte maps can
    # flip tiny triangles in floating point, which the first re-solves then spread out).
    best = (S, spread) if flips == 0 else None
    done = 0
    step = gamma
    face_edges = solver.table.face_edge.ravel()
    edge_faces = np.bincount(face_edges, minlength=len(weights))
    while done < reweightings or (best is None and done < 4 * reweightings + 8):
        edge_log_ratio = np.bincount(face_edges, weights=np.repeat(log_ratio, 3), minlength=len(weights)) / edge_faces
        trial_weights = weights * np.exp(step * edge_log_ratio)
        trial_weights /= np.exp(np.mean(np.log(trial_weights)))
        trial, trial_spread, trial_log_ratio = lift(solver.solve(trial_weights))
        done += 1
        if trial_spread < spread:
            S, spread, log_ratio, weights = trial, trial_spread, trial_log_ratio, trial_weights
            step = min(1.5 * step, 1.0)
            if _flips(S, F) == 0 and (best is None or spread < best[1]):
                best = (S, spread)
        else:
            step *= 0.5
    if best is not None:
        S, spread = best
    return S, InitReport(removed_face=removed, reweightings=done, log_area_spread=spread, flips=_flips(S, F))


def _flips(S, F):
    a, b, c = S[F[:, 0]], S[F[:, 1]], S[F[:, 2]]
    return int(np.sum(np.einsum("ij,ij->i", a, cross(b, c)) <= 0))
