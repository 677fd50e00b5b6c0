"""Morph onto another mesh (deformation mode 2): both meshes parameterized, feature pairs given.

1. The target's sphere map is turned onto the source's by the rotation that best aligns the
   feature pairs (Procrustes); the wavelet network then learns what is left of the warp, so
   each source vertex gets a warped sphere position ``W`` where its features land on the
   target's.
2. Every source vertex takes the target surface point at ``W`` through the target's geometry
   image: ``P = R(W) @ (B_target @ V_target)``.
3. Laplacian editing keeps the source's details: ``Σ A_i ‖(M⁻¹Lx)_i − R_i δ_i‖² +
   λ Σ A_i ‖x_i − P_i‖²`` with the features held on their partners, rotations re-estimated.
   Layer ``t`` uses ``rest + t · (x − rest)`` as its goal.
"""

import time

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from .bake import bake_matrix, readback_matrix
from .laplacian_editing import cotangent_laplacian, fit_rotations
from .wavelet_network import fit_network

DEFAULT_SURFACE_WEIGHT = 1.0
IMAGE_SIZE = 257


def _procrustes_rotation(A, B):
    """Rotation ``Q`` (3, 3) minimizing ‖A Qᵀ − B‖ for point sets (p, 3)."""
    U, _, Vt = np.linalg.svd(B.T @ A)
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt))])
    return U @ D @ Vt


class Morpher:
    """Source onto target through their sphere maps; see the module notes.

    Parameters
    ----------
    V, F, S : source mesh and its sphere map
    V_target, F_target, S_target : target mesh and its sphere map
    features, target_features : (p,) int   corresponding vertices, in the same order
    """

    def __init__(self, V, F, S, V_target, F_target, S_target, features, target_features, units=15,
                 surface_weight=DEFAULT_SURFACE_WEIGHT, rotation_iterations=5):
        started = time.perf_counter()
        self.V = np.asarray(V, dtype=np.float64)
        F = np.asarray(F, dtype=np.int64)
        features = np.asarray(features, dtype=np.int64)
        target_features = np.asarray(target_features, dtype=np.int64)
        if len(features) != len(target_features) or len(features) < 3:
            raise ValueError(f"need at least 3 feature pairs in the same order, got {len(features)} and "
                             f"{len(target_features)} features")
        if features.max() >= len(V) or target_features.max() >= len(V_target) or min(features.min(), target_features.min()) < 0:
            raise ValueError("a feature index is outside its mesh")
        S = np.asarray(S, dtype=np.float64)
        Q = _procrustes_rotation(np.asarray(S_target)[target_features], S[features])
        S_target = np.asarray(S_target, dtype=np.float64) @ Q.T  # the target's map, turned onto the source's
        warp_in, warp_out = S[features], S_target[target_features] - S[features]
        self.network = fit_network(warp_in, warp_out, units=units, holdout=0.25) if units else None
        W = S + (self.network(S) if self.network is not None else 0.0)
        W /= np.linalg.norm(W, axis=1, keepdims=True)
        image = bake_matrix(S_target, F_target, IMAGE_SIZE) @ np.asarray(V_target, dtype=np.float64)
        self.surface_points = readback_matrix(W, IMAGE_SIZE) @ image
        self.features, self.feature_targets = features, np.asarray(V_target, dtype=np.float64)[target_features]

        L, M = cotangent_laplacian(self.V, F)
        K = L @ sp.diags(1.0 / M) @ L
        lam = surface_weight * K.diagonal().mean() / M.mean()
        self.lam, self.L, self.M = lam, L, M
        system = (K + lam * sp.diags(M)).tocsc()
        self.free = np.setdiff1d(np.arange(len(V)), features)
        self.K_fc = system[self.free][:, features]
        self.solve_free = spla.factorized(system[self.free][:, self.free].tocsc())
        self.delta = (L @ self.V) / M[:, None]
        coo = sp.triu(L, k=1).tocoo()
        pairs = np.stack([coo.row, coo.col], axis=1)
        self.edges = np.concatenate([pairs, pairs[:, ::-1]])
        self.edge_weights = np.abs(np.concatenate([coo.data, coo.data]))
        self.iterations = rotation_iterations
        self.result = self._solve()
        self.setup_seconds = time.perf_counter() - started

    def _solve(self):
        X = self.surface_points.copy()
        X[self.features] = self.feature_targets
        n = len(self.V)
        for iteration in range(self.iterations + 1):
            R = fit_rotations(self.V, X, self.edges, self.edge_weights, n)
            rhs = self.L @ np.einsum("nij,nj->ni", R, self.delta) + self.lam * self.M[:, None] * self.surface_points
            b = rhs[self.free] - self.K_fc @ self.feature_targets
            X[self.free] = np.column_stack([self.solve_free(b[:, c]) for c in range(3)])
        return X

    def layer(self, t):
        """The layer at ``t`` in [0, 1] and its report (feature alignment error: Σ distances)."""
        X = self.V + t * (self.result - self.V)
        goal = self.V[self.features] + t * (self.feature_targets - self.V[self.features])
        return X, {"t": t, "feature_alignment_error": float(np.linalg.norm(X[self.features] - goal, axis=1).sum()),
                   "network_alignment_error": float(np.linalg.norm(
                       self.surface_points[self.features] - self.feature_targets, axis=1).sum()),
                   "surface_gap_rms": float(np.sqrt(np.mean(np.sum((self.result - self.surface_points) ** 2, axis=1))))}
