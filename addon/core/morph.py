"""Morph onto another mesh (deformation mode 2): both meshes parameterized, feature pairs given.

1. The target's sphere map is turned onto the source's by the rotation that best aligns the
   feature pairs (Procrustes); the wavelet network then learns what is left of the warp, so
   each source vertex gets a warped sphere position ``W`` where its features land on the
   target's. A network whose warp would fold the source's triangles over on the sphere is
   refused (it has placed a unit where no feature holds it); fewer units are kept instead.
2. Every source vertex takes the target surface point at ``W`` through the target's geometry
   image: ``P = R(W) @ (B_target @ V_target)``.
3. Laplacian editing keeps the source's details: ``Σ A_i ‖(M⁻¹Lx)_i − R_i δ_i‖² +
   λ Σ A_i ‖x_i − P_i‖²`` with the features held on their partners, rotations re-estimated.
   Layer ``t`` uses ``rest + t · (x − rest)`` as its goal.
"""

import time

import numpy as np

from .bake import bake_matrix, readback_matrix
from .laplacian_editing import LaplacianEditor
from .threads import one_blas_thread
from .wavelet_network import fit_network

DEFAULT_SURFACE_WEIGHT = 1.0
IMAGE_SIZE = 257


def folded_triangles(S, F):
    """How many of the triangles ``F`` (m, 3) face inward (or are flat) at the sphere positions ``S`` (n, 3)."""
    a, b, c = S[F[:, 0]], S[F[:, 1]], S[F[:, 2]]
    return int(np.count_nonzero(np.einsum("ij,ij->i", np.cross(b - a, c - a), a + b + c) <= 0))


def _warped(S, network):
    """Sphere positions (n, 3) moved by the network's warp and put back on the sphere."""
    W = S + network(S)
    return W / np.linalg.norm(W, axis=1, keepdims=True)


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

    @one_blas_thread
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
        folds = folded_triangles(S, F)
        self.network = fit_network(warp_in, warp_out, units=units, holdout=0.25, admissible=lambda network: (
            folded_triangles(_warped(S, network), F) <= folds)) if units else None
        W = _warped(S, self.network) if self.network is not None else S
        image = bake_matrix(S_target, F_target, IMAGE_SIZE) @ np.asarray(V_target, dtype=np.float64)
        self.surface_points = readback_matrix(W, IMAGE_SIZE) @ image
        self.features, self.feature_targets = features, np.asarray(V_target, dtype=np.float64)[target_features]

        editor = LaplacianEditor(self.V, F, features, pull_weight=surface_weight)
        self.result = editor.solve(self.feature_targets, self.surface_points, rotation_iterations,
                                   pull=self.surface_points)
        self.setup_seconds = time.perf_counter() - started

    @one_blas_thread
    def layer(self, t):
        """The layer at ``t`` in [0, 1] and its report (feature alignment error: Σ distances)."""
        X = self.V + t * (self.result - self.V)
        goal = self.V[self.features] + t * (self.feature_targets - self.V[self.features])
        return X, {"t": t, "feature_alignment_error": float(np.linalg.norm(X[self.features] - goal, axis=1).sum()),
                   "network_alignment_error": float(np.linalg.norm(
                       self.surface_points[self.features] - self.feature_targets, axis=1).sum()),
                   "surface_gap_rms": float(np.sqrt(np.mean(np.sum((self.result - self.surface_points) ** 2, axis=1))))}
