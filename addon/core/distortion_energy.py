"""Symmetric Dirichlet distortion of a map from a mesh onto the sphere, with a PSD Hessian.

Each mesh triangle maps linearly onto the flat triangle spanned by its three sphere points,
seen along their mean direction. With ``J`` the 2×2 Jacobian of that map and ``σ₁, σ₂`` its
singular values, the energy is ``Σ_t A_t (σ₁² + σ₂² + σ₁⁻² + σ₂⁻² + β(σ₁σ₂ + 1/(σ₁σ₂) − 2))``:
it penalizes stretch in both directions, so it balances angle and area distortion (β moves
the balance towards area), and it grows without bound as a spherical triangle collapses,
which keeps every accepted step orientation-preserving.
The Hessian is the per-triangle projected Newton matrix (analytic eigensystem of the
isotropic energy, negative eigenvalues clamped; Smith, de Goes and Kim 2019).
"""

import numpy as np

from .vector import cross

CHUNK = 8192  # triangles per pass of the derivatives: their temporaries stay cache-sized


def _frames(P, F, normal=None):
    """Orthonormal frames ``x, y`` (m, 3) of planes through the triangles ``P[F]``.

    The plane is the triangle's own plane, or the plane orthogonal to the unit ``normal``
    (m, 3) when given; ``x`` follows the first edge.
    """
    e1 = P[F[:, 1]] - P[F[:, 0]]
    if normal is None:
        normal = cross(e1, P[F[:, 2]] - P[F[:, 0]])
        normal = normal / np.linalg.norm(normal, axis=1, keepdims=True)
    x = e1 - np.einsum("ij,ij->i", e1, normal)[:, None] * normal
    x /= np.linalg.norm(x, axis=1, keepdims=True)
    return x, cross(normal, x)


def _edge_matrices(P, F, x, y):
    """``[[e1·x, e2·x], [e1·y, e2·y]]`` per triangle, flattened row-major to (m, 4)."""
    e1 = P[F[:, 1]] - P[F[:, 0]]
    e2 = P[F[:, 2]] - P[F[:, 0]]
    return np.stack([np.einsum("ij,ij->i", e1, x), np.einsum("ij,ij->i", e2, x),
                     np.einsum("ij,ij->i", e1, y), np.einsum("ij,ij->i", e2, y)], axis=1)


def _product(A, B):
    """Row-major flattened 2×2 products ``A @ B``: (m, 4), (m, 4) → (m, 4)."""
    return np.stack([A[:, 0] * B[:, 0] + A[:, 1] * B[:, 2], A[:, 0] * B[:, 1] + A[:, 1] * B[:, 3],
                     A[:, 2] * B[:, 0] + A[:, 3] * B[:, 2], A[:, 2] * B[:, 1] + A[:, 3] * B[:, 3]], axis=1)


def _inverse(A):
    det = A[:, 0] * A[:, 3] - A[:, 1] * A[:, 2]
    return np.stack([A[:, 3], -A[:, 1], -A[:, 2], A[:, 0]], axis=1) / det[:, None]


def _outer(u, v):
    """Flattened ``u vᵀ`` for 2-vectors given as (m, 2) arrays."""
    return np.stack([u[:, 0] * v[:, 0], u[:, 0] * v[:, 1], u[:, 1] * v[:, 0], u[:, 1] * v[:, 1]], axis=1)


def svd2(J):
    """Signed SVD of 2×2 matrices ``J = R(φ) diag(σ₁, σ₂) R(ψ)ᵀ`` with rotations ``R``.

    Parameters
    ----------
    J : (m, 4) float, row-major flattened

    Returns
    -------
    phi : (m,), sigma : (m, 2) with ``σ₁ ≥ |σ₂|`` (``σ₂ < 0`` when det J < 0), psi : (m,)
    """
    a, b, c, d = J.T
    E, Fh, G, H = (a + d) / 2, (a - d) / 2, (c + b) / 2, (c - b) / 2
    a1, a2 = np.arctan2(G, Fh), np.arctan2(H, E)
    Q, R = np.hypot(E, H), np.hypot(Fh, G)
    return (a2 + a1) / 2, np.stack([Q + R, Q - R], axis=1), (a1 - a2) / 2


def _psi(s1, s2, beta):
    """Per-unit-area energy of singular values ``s1, s2``: symmetric Dirichlet + β·area term."""
    det = s1 * s2
    return s1 ** 2 + s2 ** 2 + s1 ** -2 + s2 ** -2 + beta * (det + 1 / det - 2)


class SymmetricDirichlet:
    """Distortion energy of sphere positions against a fixed mesh.

    Parameters
    ----------
    V : (n, 3) float   mesh positions (any scale: the mesh is scaled to area 4π)
    F : (m, 3) int     triangles
    area_weight : float
        β ≥ 0 of the extra area term ``β·(det J + 1/det J − 2)``, which trades angle for area
        uniformity (what the geometry image's sampling needs).
    """

    def __init__(self, V, F, area_weight=0.0):
        self.area_weight = float(area_weight)
        V = np.asarray(V, dtype=np.float64)
        self.F = np.asarray(F, dtype=np.int64)
        self.n = len(V)
        Dm = _edge_matrices(V, self.F, *_frames(V, self.F))
        area = 0.5 * np.abs(Dm[:, 0] * Dm[:, 3] - Dm[:, 1] * Dm[:, 2])
        scale = np.sqrt(4 * np.pi / area.sum())
        self.area = area * scale ** 2
        self.Dm_inv = _inverse(Dm * scale)
        # J = Σ_corner u_corner ⊗ G[corner]: row c of G is d(J row)/d(u_c), (m, 3, 2).
        rows = self.Dm_inv.reshape(-1, 2, 2)
        self.G = np.stack([-(rows[:, 0] + rows[:, 1]), rows[:, 0], rows[:, 1]], axis=1)
        self._corner_gradients = None  # (m, 3, 3) scratch of derivatives(), allocated once

    def feasible(self, S):
        """True when every spherical triangle is positively oriented (det(a, b, c) > 0)."""
        a, b, c = S[self.F[:, 0]], S[self.F[:, 1]], S[self.F[:, 2]]
        return bool(np.all(np.einsum("ij,ij->i", a, cross(b, c)) > 0))

    def _jacobians(self, S, part=slice(None)):
        """Jacobians (m, 4) of the map onto each sphere triangle seen along its mean direction
        (of the triangles ``part``, default all).

        Projecting onto the plane orthogonal to ``a + b + c`` (not the chord plane) makes the
        projected area ``3·det(a, b, c) / (2|a + b + c|)``, so the energy's barrier at zero
        area is exactly the flip of the spherical triangle.
        """
        F = self.F[part]
        m = S[F].sum(axis=1)
        m_norm = np.linalg.norm(m, axis=1)
        normal = m / m_norm[:, None]
        x, y = _frames(S, F, normal)
        return _product(_edge_matrices(S, F, x, y), self.Dm_inv[part]), x, y, normal, m_norm

    def value(self, S):
        """Energy of positions ``S`` (n, 3); ``inf`` when a triangle is flipped or degenerate."""
        if not self.feasible(S):
            return np.inf
        density = np.empty(len(self.F))
        for start in range(0, len(self.F), CHUNK):  # chunks: no mesh-sized temporaries
            part = slice(start, start + CHUNK)
            sigma = svd2(self._jacobians(S, part)[0])[1]
            if np.any(sigma[:, 1] <= 0):
                return np.inf
            density[part] = _psi(sigma[:, 0], sigma[:, 1], self.area_weight)
        return float(np.sum(self.area * density))

    def derivatives(self, S, T, hessians=None):
        """Energy, gradient and per-triangle PSD Hessians in the vertices' tangent coordinates.

        Parameters
        ----------
        S : (n, 3) float    positions on the unit sphere
        T : (n, 3, 2) float orthonormal tangent basis at each position
        hessians : (m, 6, 6) float64 array or None
            Filled and returned instead of a new array (an optimizer's buffer: on a large mesh
            a fresh array every iteration costs more in page faults than in arithmetic).

        Returns
        -------
        value : float
        gradient : (n, 3) float64
            Euclidean gradient (the caller projects it; its radial part is the curvature term).
        hessians : (m, 6, 6) float64
            PSD approximation of each triangle's Hessian in the tangent coordinates of its
            corners ``(a, b, c)``, two per corner.
        """
        value = 0.0
        if self._corner_gradients is None:
            self._corner_gradients = np.empty((len(self.F), 3, 3))
        corner_gradients = self._corner_gradients
        if hessians is None:
            hessians = np.empty((len(self.F), 6, 6))
        for start in range(0, len(self.F), CHUNK):
            part = slice(start, start + CHUNK)
            chunk_value, corner_gradients[part], hessians[part] = self._triangle_derivatives(S, T, part)
            value += chunk_value
        gradient = np.empty((self.n, 3))
        for d in range(3):
            gradient[:, d] = np.bincount(self.F.ravel(), weights=corner_gradients[:, :, d].ravel(), minlength=self.n)
        return value, gradient, hessians

    def _triangle_derivatives(self, S, T, part):
        """Energy, corner gradients (k, 3, 3) and PSD Hessians (k, 6, 6) of the triangles ``part``."""
        F, G, area, beta = self.F[part], self.G[part], self.area[part], self.area_weight
        J, x, y, normal, m_norm = self._jacobians(S, part)
        phi, sigma, psi = svd2(J)
        s1, s2 = sigma[:, 0], sigma[:, 1]
        det = s1 * s2
        value = float(np.sum(area * _psi(s1, s2, beta)))
        psi1 = 2 * s1 - 2 * s1 ** -3 + beta * (s2 - 1 / (s1 * det))
        psi2 = 2 * s2 - 2 * s2 ** -3 + beta * (s1 - 1 / (s2 * det))

        u1, u2 = np.stack([np.cos(phi), np.sin(phi)], 1), np.stack([-np.sin(phi), np.cos(phi)], 1)
        v1, v2 = np.stack([np.cos(psi), np.sin(psi)], 1), np.stack([-np.sin(psi), np.cos(psi)], 1)
        d1, d2 = _outer(u1, v1), _outer(u2, v2)
        P = psi1[:, None] * d1 + psi2[:, None] * d2  # dψ/dJ
        # dψ/du_c[i] = Σ_j P[i, j] G[c, j]: frame-coordinate gradient of each corner, (m, 3, 2).
        g_u = np.stack([G[:, :, 0] * P[:, None, 0] + G[:, :, 1] * P[:, None, 1],
                        G[:, :, 0] * P[:, None, 2] + G[:, :, 1] * P[:, None, 3]], axis=2)
        g_u *= area[:, None, None]

        # Eigensystem of d²ψ/dJ²: two scaling modes, twist, flip; negatives clamped to 0.
        twist = (_outer(u2, v1) - _outer(u1, v2)) / np.sqrt(2)
        flip = (_outer(u2, v1) + _outer(u1, v2)) / np.sqrt(2)
        lam_twist = 2 - 2 * (s1 ** -3 + s2 ** -3) / (s1 + s2) + beta * (1 - det ** -2)
        lam_flip = 2 + 2 * (s1 * s1 + s1 * s2 + s2 * s2) / det ** 3 + beta * (det ** -2 - 1)
        h11 = 2 + 6 * s1 ** -4 + 2 * beta / (s1 ** 2 * det)
        h22 = 2 + 6 * s2 ** -4 + 2 * beta / (s2 ** 2 * det)
        h12 = beta * (1 + det ** -2)
        mean, half_gap = (h11 + h22) / 2, np.hypot((h11 - h22) / 2, h12)
        angle = 0.5 * np.arctan2(2 * h12, h11 - h22)
        cos, sin = np.cos(angle)[:, None], np.sin(angle)[:, None]
        modes = np.stack([cos * d1 + sin * d2, cos * d2 - sin * d1, twist, flip], axis=1)  # (m, 4, 4)
        eigen = np.maximum(np.stack([mean + half_gap, mean - half_gap, lam_twist, lam_flip], axis=1), 0.0)

        # Tangent coordinates z_c of corner c move its frame coordinates by R_c z_c with
        # R_c = frames @ T_c, so dJ_ij/dz_cp = R_c[i, p]·G_c[j] and each mode Q contributes
        # λ·r rᵀ with r_cp = Σ_ij Q_ij K[ij, cp], K[ij, cp] = R_c[i, p]·G_c[j].
        R = np.stack([x, y], axis=1)[:, None] @ T[F]  # (m, corner, 2, 2): R[c, i, p]
        K = R.transpose(0, 2, 1, 3)[:, :, None] * G.transpose(0, 2, 1)[:, None, :, :, None]  # (m, i, j, c, p)
        r = modes @ K.reshape(len(F), 4, 6)  # (m, mode, 6)
        hessians = (np.swapaxes(r, 1, 2) * (area[:, None] * eigen)[:, None, :]) @ r

        g3 = g_u[:, :, 0, None] * x[:, None] + g_u[:, :, 1, None] * y[:, None]  # (m, corner, xyz)
        # The projection plane turns with a + b + c; that adds the same vector to each corner.
        e1 = S[F[:, 1]] - S[F[:, 0]]
        e2 = S[F[:, 2]] - S[F[:, 0]]
        turn = -(np.einsum("ij,ij->i", e1, normal)[:, None] * g3[:, 1]
                 + np.einsum("ij,ij->i", e2, normal)[:, None] * g3[:, 2]) / m_norm[:, None]
        g3 = g3 + turn[:, None, :]

        return value, g3, hessians
