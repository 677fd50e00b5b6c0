"""Laplacian mesh editing with rotation-aware differential coordinates (DESIGN §Pipeline 5).

The editor minimizes ``Σ_i A_i ‖(M⁻¹ L x)_i − R_i δ_i‖²`` over the free vertices, where ``L`` is
the cotangent Laplacian, ``M`` the lumped (barycentric) vertex areas, ``δ = M⁻¹ L V`` the rest
shape's differential coordinates and ``R_i`` a rotation per vertex. Constrained vertices
(handles and everything outside the region of interest) are held exactly. The normal
equations ``L M⁻¹ L x = L R δ`` have a matrix that depends only on the rest mesh and the
constrained set, so it is factorized once and reused for every layer and every iteration.

Rotations: ``R_i`` starts from a guide deformation (for instance the wavelet network's
prediction) and is re-estimated from the solution a few times, each vertex's rotation being
the best fit (Procrustes, cotangent weights) between its rest and deformed one-ring edges.
With identity rotations the solution is the biharmonic displacement of the constraints.
"""

import numpy as np
import scipy.sparse as sp

from .sparse_spd import spd_solver
from .vector import cross, cross_columns


def cotangent_laplacian(V, F):
    """``L`` (n, n) = D − W with ``w_ij = (cot α + cot β) / 2`` and lumped areas ``M`` (n,).

    ``L`` is symmetric positive semidefinite; ``M`` is one third of the incident triangle areas.
    """
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64)
    n = len(V)
    rows, cols, weights = [], [], []
    doubled_area = np.linalg.norm(cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]]), axis=1)
    safe = np.maximum(doubled_area, 1e-300)
    for corner in range(3):
        i, j, k = F[:, corner], F[:, (corner + 1) % 3], F[:, (corner + 2) % 3]
        a, b = V[j] - V[i], V[k] - V[i]
        cot = np.einsum("ij,ij->i", a, b) / safe  # the angle at i faces edge j–k
        rows += [j, k]
        cols += [k, j]
        weights += [0.5 * cot, 0.5 * cot]
    W = sp.csr_matrix((np.concatenate(weights), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n))
    L = sp.diags(np.asarray(W.sum(axis=1)).ravel()) - W
    M = np.bincount(F.ravel(), weights=np.repeat(doubled_area / 6.0, 3), minlength=n)
    return L.tocsr(), np.maximum(M, 1e-300)


def _cofactor(X):
    """Cofactor matrices (3, 3, k) and determinants (k,) of ``X`` (3, 3, k): ``X⁻ᵀ = cofactor / det``.

    Matrices last, so that every entry is one contiguous (k,) row (3× faster than (k, 3, 3))."""
    c0, c1, c2 = X[:, 0], X[:, 1], X[:, 2]
    C = np.stack([cross_columns(c1, c2), cross_columns(c2, c0), cross_columns(c0, c1)], axis=1)
    return C, (c0 * C[:, 0]).sum(axis=0)


def closest_rotations(A, iterations=20):
    """The rotations (k, 3, 3) nearest to each ``A`` (k, 3, 3) in the Frobenius norm.

    Determinant-scaled Newton iteration on the polar factor, ``X ← (γX + (γX)⁻ᵀ) / 2`` with
    ``γ = |det X|^(-1/3)`` (3×3 cofactors, so it runs on all matrices at once — about 10× faster
    than a batched SVD). Matrices that are nearly singular or turn orientation (det ≤ 0) have
    no nearby positive polar factor; they take an SVD with the smallest axis flipped instead.
    """
    A = np.asarray(A, dtype=np.float64)
    X = A.copy()
    scale = np.maximum(np.linalg.norm(A, axis=(1, 2)), 1e-300)
    _, det = _cofactor(A.transpose(1, 2, 0))
    newton = det > 1e-6 * scale ** 3
    Y = np.ascontiguousarray(A[newton].transpose(1, 2, 0)) / scale[newton]
    for _ in range(iterations):  # quadratic convergence: usually 5-7 steps to rounding level
        C, d = _cofactor(Y)
        gamma = np.abs(d) ** (-1.0 / 3.0)
        step = 0.5 * (gamma * Y + C / (gamma * d))
        change = np.abs(step - Y).max(initial=0.0)
        Y = step
        if change < 1e-14:
            break
    X[newton] = Y.transpose(2, 0, 1)
    rest = ~newton
    if rest.any():
        U, _, Vt = np.linalg.svd(A[rest])
        flip = np.linalg.det(U @ Vt) < 0
        U[flip, :, 2] *= -1
        X[rest] = U @ Vt
    return X


class RotationFit:
    """Per-vertex rotations best mapping the rest one-ring edges onto a deformed mesh's.

    ``edges`` (e, 2): each undirected edge once; ``weights`` (e,). A vertex's fit sums
    ``w (x_i − x_j)(v_i − v_j)ᵀ`` over its edges, which is the same matrix from either end, so the
    (e, 9) outer products are computed once and summed onto both ends by one sparse product.
    """

    def __init__(self, V, edges, weights):
        i, j = edges[:, 0], edges[:, 1]
        self.i, self.j = i, j
        self.weighted_rest = weights[:, None] * (V[i] - V[j])  # (e, 3)
        e, n = len(edges), len(V)
        self.ends = sp.csr_matrix((np.ones(2 * e), (np.concatenate([i, j]), np.tile(np.arange(e), 2))), shape=(n, e))

    def __call__(self, X):
        """Rotations (n, 3, 3): for each vertex the R maximizing Σ w (R e_rest)·e_new."""
        e_new = X[self.i] - X[self.j]
        outer = (e_new[:, :, None] * self.weighted_rest[:, None, :]).reshape(-1, 9)
        return closest_rotations((self.ends @ outer).reshape(-1, 3, 3))


class LaplacianEditor:
    """Factorized editing system of one rest mesh and one set of constrained vertices.

    Parameters
    ----------
    V, F : the rest mesh, (n, 3) and (m, 3)
    constrained : (c,) int   vertices held at given positions (handles plus the fixed region)
    pull_weight : float      0, or the weight of an extra term ``λ Σ A_i ‖x_i − P_i‖²`` that pulls
                             every vertex towards given points ``P`` (``solve(pull=P)``), with ``λ`` this
                             weight times the mean diagonal of ``LM⁻¹L`` over the mean area
    """

    def __init__(self, V, F, constrained, pull_weight=0.0):
        self.V = np.asarray(V, dtype=np.float64)
        n = len(self.V)
        self.constrained = np.asarray(constrained, dtype=np.int64)  # targets come in this order
        if len(self.constrained) == 0:
            raise ValueError("Laplacian editing needs at least one constrained vertex")
        if self.constrained.min() < 0 or self.constrained.max() >= n:
            raise ValueError("a constrained vertex index is outside the mesh")
        if len(np.unique(self.constrained)) != len(self.constrained):
            raise ValueError("a vertex is constrained twice")
        self.free = np.setdiff1d(np.arange(n), self.constrained)
        L, M = cotangent_laplacian(self.V, F)
        self.L, self.M = L, M
        with np.errstate(over="ignore", invalid="ignore"):  # collapsed triangles: refused below
            K = L @ sp.diags(1.0 / M) @ L
            self.delta = (L @ self.V) / M[:, None]  # δ = M⁻¹ L V
        if not (np.isfinite(K.data).all() and np.isfinite(self.delta).all()):
            raise ValueError("the rest mesh has collapsed (zero-area) triangles, which Laplacian editing cannot weigh")
        self.pull = pull_weight * K.diagonal().mean() / M.mean()
        K = (K + self.pull * sp.diags(M)).tocsc() if self.pull else K.tocsc()
        self.K_fc = K[self.free][:, self.constrained]
        self.solve_free = spd_solver(K[self.free][:, self.free]) if len(self.free) else None
        coo = sp.triu(L, k=1).tocoo()
        # |cot| keeps obtuse pairs from flipping
        self.fit_rotations = RotationFit(self.V, np.stack([coo.row, coo.col], axis=1), np.abs(coo.data))

    def energy(self, X):
        """``Σ A_i ‖(M⁻¹LX)_i − R_i δ_i‖²`` with each ``R_i`` fitted to ``X``: lower is a better solve."""
        R = self.fit_rotations(X)
        residual = (self.L @ X) / self.M[:, None] - np.einsum("nij,nj->ni", R, self.delta)
        return float(np.sum(self.M[:, None] * residual ** 2))

    def interpolate(self, values):
        """The biharmonic field (n, 3) that takes ``values`` (c, 3) at the constrained vertices."""
        X = np.zeros((len(self.V), 3))
        X[self.constrained] = values
        if self.solve_free is not None:
            b = -(self.K_fc @ np.asarray(values, dtype=np.float64))
            X[self.free] = self.solve_free(b)
        return X

    def solve(self, targets, guide=None, iterations=3, pull=None):
        """Positions (n, 3) with the constrained vertices at ``targets`` (c, 3).

        ``guide`` (n, 3): a deformation to take the first rotations from (None: identity);
        ``iterations``: rotation re-estimations from the solution after the first solve;
        ``pull`` (n, 3): the points of the pull term (required when ``pull_weight`` was set).
        """
        if bool(self.pull) != (pull is not None):
            raise ValueError("pull points go with an editor made with a pull weight, and only with one")
        targets = np.asarray(targets, dtype=np.float64)
        X = self.V.copy() if guide is None else np.asarray(guide, dtype=np.float64).copy()
        X[self.constrained] = targets
        R = None if guide is None else self.fit_rotations(X)
        for iteration in range(iterations + 1):
            delta = self.delta if R is None else np.einsum("nij,nj->ni", R, self.delta)
            rhs = self.L @ delta  # L R δ (the areas cancel: M · M⁻¹)
            if pull is not None:
                rhs = rhs + self.pull * self.M[:, None] * pull
            if self.solve_free is not None:
                b = rhs[self.free] - self.K_fc @ targets
                X[self.free] = self.solve_free(b)
            if iteration < iterations:
                R = self.fit_rotations(X)
        return X
