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

from .threads import chunks, thread_map
from .vector import corner_columns, cross, cross_columns, dot_columns


def _frames(P, F):
    """Orthonormal frames ``x, y`` (m, 3) of the planes of the triangles ``P[F]``; ``x`` follows
    the first edge."""
    e1 = P[F[:, 1]] - P[F[:, 0]]
    normal = cross(e1, P[F[:, 2]] - P[F[:, 0]])
    x = e1 / np.linalg.norm(e1, axis=1, keepdims=True)
    return x, cross(normal / np.linalg.norm(normal, axis=1, keepdims=True), x)


def _edge_matrices(P, F, x, y):
    """``[[e1·x, e2·x], [e1·y, e2·y]]`` per triangle, flattened row-major to (m, 4)."""
    e1 = P[F[:, 1]] - P[F[:, 0]]
    e2 = P[F[:, 2]] - P[F[:, 0]]
    return np.stack([np.einsum("ij,ij->i", e1, x), np.einsum("ij,ij->i", e2, x),
                     np.einsum("ij,ij->i", e1, y), np.einsum("ij,ij->i", e2, y)], axis=1)


def _inverse(A):
    det = A[:, 0] * A[:, 3] - A[:, 1] * A[:, 2]
    return np.stack([A[:, 3], -A[:, 1], -A[:, 2], A[:, 0]], axis=1) / det[:, None]


def svd2(a, b, c, d):
    """Signed SVD of 2×2 matrices ``[[a, b], [c, d]] = R(φ) diag(σ₁, σ₂) R(ψ)ᵀ`` with rotations ``R``.

    Parameters
    ----------
    a, b, c, d : (m,) float, the entries row by row

    Returns
    -------
    phi, s1, s2, psi : (m,) with ``σ₁ ≥ |σ₂|`` (``σ₂ < 0`` when the determinant is negative)
    """
    E, Fh, G, H = (a + d) / 2, (a - d) / 2, (c + b) / 2, (c - b) / 2
    a1, a2 = np.arctan2(G, Fh), np.arctan2(H, E)
    Q, R = np.hypot(E, H), np.hypot(Fh, G)
    return (a2 + a1) / 2, Q + R, Q - R, (a1 - a2) / 2


def _psi(s1, s2, beta):
    """Per-unit-area energy of singular values ``s1, s2``: symmetric Dirichlet + β·area term."""
    i1, i2 = 1 / s1, 1 / s2
    return s1 * s1 + s2 * s2 + i1 * i1 + i2 * i2 + beta * (s1 * s2 + i1 * i2 - 2)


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
        # The arithmetic below runs on component rows ((k,) arrays), not on (k, 4) or (k, 3, 2)
        # blocks, whose strided columns cost numpy several times more per element.
        self._Dm_inv = np.ascontiguousarray(_inverse(Dm * scale).T)  # (4, m): J = edges @ Dm⁻¹
        # J = Σ_corner u_corner ⊗ G[corner]: G[c, j] = d(J row)/d(u_c)[j], (3 corners, 2, m).
        d0, d1, d2, d3 = self._Dm_inv
        self._G = np.array([[-(d0 + d2), -(d1 + d3)], [d0, d1], [d2, d3]])
        self._corners = np.ascontiguousarray(self.F.T)  # (3, m)
        self._corner_gradients = None  # (3 xyz, 3 corners, m) scratch of derivatives(), allocated once

    def restricted(self, faces, vertices):
        """The same energy over the triangles ``faces`` (k,) only, on the vertices ``vertices``
        (which must include every corner of them), renumbered in that order."""
        sub = object.__new__(SymmetricDirichlet)
        sub.area_weight = self.area_weight
        local = np.full(self.n, -1)
        local[vertices] = np.arange(len(vertices))
        sub.F = local[self.F[faces]]
        sub.n = len(vertices)
        sub.area = self.area[faces]
        sub._Dm_inv = np.ascontiguousarray(self._Dm_inv[:, faces])
        sub._G = np.ascontiguousarray(self._G[:, :, faces])
        sub._corners = np.ascontiguousarray(sub.F.T)
        sub._corner_gradients = None
        return sub

    def triangle_values(self, S):
        """Energy of each triangle (m,) at positions ``S`` (n, 3); inf where flipped."""
        _, s1, s2, _ = svd2(*self._jacobians(np.ascontiguousarray(S.T), slice(0, len(self.F)))[0])
        return np.where(s2 > 0, self.area * _psi(s1, s2, self.area_weight), np.inf)

    def _jacobians(self, St, part):
        """Jacobians of the map onto the sphere triangles ``part``, seen along their mean directions.

        ``St`` is the (3, n) transposed positions. Projecting onto the plane orthogonal to
        ``a + b + c`` (not the chord plane) makes the projected area ``3·det(a, b, c) / (2|a + b + c|)``,
        so the energy's barrier at zero area is exactly the flip of the spherical triangle.

        Returns the four entries of J (k,) each, the frame ``x, y`` (3, k) and the frame-turn
        terms ``e1·n, e2·n, |a + b + c|`` (k,).
        """
        a, b, c = corner_columns(St, self._corners[:, part])
        mean = a + b + c
        mean_norm = np.sqrt(dot_columns(mean, mean))
        normal = mean / mean_norm
        e1, e2 = b - a, c - a
        e1n, e2n = dot_columns(e1, normal), dot_columns(e2, normal)
        x = e1 - e1n * normal
        e1x = np.sqrt(dot_columns(x, x))  # e1 in the frame is (e1x, 0): x follows it, y is orthogonal
        x /= e1x
        y = cross_columns(normal, x)
        e2x, e2y = dot_columns(e2, x), dot_columns(e2, y)
        d0, d1, d2, d3 = self._Dm_inv[:, part]
        J = (e1x * d0 + e2x * d2, e1x * d1 + e2x * d3, e2y * d2, e2y * d3)
        return J, x, y, (e1n, e2n, mean_norm)

    def value(self, S):
        """Energy of positions ``S`` (n, 3); ``inf`` when a triangle is flipped or degenerate."""
        St = np.ascontiguousarray(S.T)

        def chunk_value(part):
            _, s1, s2, _ = svd2(*self._jacobians(St, part)[0])
            # det J has the sign of det(a, b, c) (the projected area is 3·det / (2|a + b + c|)), so
            # this is the flip test; written so that NaN from a degenerate triangle fails it too.
            if not np.all(s2 > 0):
                return np.inf
            return float(np.sum(self.area[part] * _psi(s1, s2, self.area_weight)))

        return sum(thread_map(chunk_value, chunks(len(self.F))), 0.0)

    def derivatives(self, S, T, hessians=None):
        """Energy, gradient and per-triangle PSD Hessians in the vertices' tangent coordinates.

        Parameters
        ----------
        S : (n, 3) float    positions on the unit sphere
        T : (n, 3, 2) float orthonormal tangent basis at each position
        hessians : (6, 6, m) float64 array or None
            Filled and returned instead of a new array (an optimizer's buffer: on a large mesh
            a fresh array every iteration costs more in page faults than in arithmetic).

        Returns
        -------
        value : float
        gradient : (n, 3) float64
            Euclidean gradient (the caller projects it; its radial part is the curvature term).
        hessians : (6, 6, m) float64
            PSD approximation of each triangle's Hessian in the tangent coordinates of its
            corners ``(a, b, c)``, two per corner; entry ``[2c + p, 2c' + q, t]`` of triangle t.
        """
        m = len(self.F)
        if self._corner_gradients is None:
            self._corner_gradients = np.empty((3, 3, m))
        if hessians is None:
            hessians = np.empty((6, 6, m))
        St = np.ascontiguousarray(S.T)
        Tt = np.ascontiguousarray(T.transpose(2, 1, 0))  # (2 tangents, 3 xyz, n)
        value = sum(thread_map(lambda part: self._triangle_derivatives(
            St, Tt, part, self._corner_gradients[:, :, part], hessians[:, :, part]), chunks(m)), 0.0)
        gradient = np.empty((self.n, 3))
        for d in range(3):
            gradient[:, d] = np.bincount(self._corners.ravel(), weights=self._corner_gradients[d].ravel(),
                                         minlength=self.n)
        return value, gradient, hessians

    def _triangle_derivatives(self, St, Tt, part, corner_gradients, hessians):
        """Energy of the triangles ``part``; fills their corner gradients (3 xyz, 3 corners, k) and
        PSD Hessians (6, 6, k)."""
        G, area, beta = self._G[:, :, part], self.area[part], self.area_weight
        J, x, y, (e1n, e2n, mean_norm) = self._jacobians(St, part)
        phi, s1, s2, psi = svd2(*J)
        value = float(np.sum(area * _psi(s1, s2, beta)))
        i1, i2 = 1 / s1, 1 / s2  # reciprocal powers: numpy's x ** -k is ~3× slower than products
        i1_3, i2_3, idet = i1 * i1 * i1, i2 * i2 * i2, i1 * i2
        psi1 = 2 * s1 - 2 * i1_3 + beta * (s2 - i1 * idet)
        psi2 = 2 * s2 - 2 * i2_3 + beta * (s1 - i2 * idet)
        u1 = (np.cos(phi), np.sin(phi))
        u2 = (-u1[1], u1[0])
        v1 = (np.cos(psi), np.sin(psi))
        v2 = (-v1[1], v1[0])
        # J = R(φ) diag(σ) R(ψ)ᵀ, so for the outer product u vᵀ of its singular vectors,
        # d(u·J v)/d(frame coordinates of corner c) = (G_c·v) u: these carry the gradient
        # dψ/dJ = ψ₁ u₁v₁ᵀ + ψ₂ u₂v₂ᵀ and every Hessian mode below.
        Gv1 = [G[c, 0] * v1[0] + G[c, 1] * v1[1] for c in range(3)]
        Gv2 = [G[c, 0] * v2[0] + G[c, 1] * v2[1] for c in range(3)]

        g1, g2 = area * psi1, area * psi2
        for c in range(3):  # frame gradient (gx, gy) of corner c in xyz, (3, k)
            gx = g1 * Gv1[c] * u1[0] + g2 * Gv2[c] * u2[0]
            gy = g1 * Gv1[c] * u1[1] + g2 * Gv2[c] * u2[1]
            corner_gradients[:, c] = gx * x + gy * y
        # The projection plane turns with a + b + c; that adds the same vector to each corner.
        turn = -(e1n * corner_gradients[:, 1] + e2n * corner_gradients[:, 2]) / mean_norm
        corner_gradients += turn[:, None]

        # Eigensystem of d²ψ/dJ²: two scaling modes, twist, flip; negatives clamped to 0.
        idet_2 = idet * idet
        lam_twist = 2 - 2 * (i1_3 + i2_3) / (s1 + s2) + beta * (1 - idet_2)
        lam_flip = 2 + 2 * (s1 * s1 + s1 * s2 + s2 * s2) * idet_2 * idet + beta * (idet_2 - 1)
        h11 = 2 + 6 * i1_3 * i1 + 2 * beta * i1 * i1 * idet
        h22 = 2 + 6 * i2_3 * i2 + 2 * beta * i2 * i2 * idet
        h12 = beta * (1 + idet_2)
        mean, half_gap = (h11 + h22) / 2, np.hypot((h11 - h22) / 2, h12)
        angle = 0.5 * np.arctan2(2 * h12, h11 - h22)
        cos, sin = np.cos(angle), np.sin(angle)
        weights = area * np.maximum(np.array([mean + half_gap, mean - half_gap, lam_twist, lam_flip]), 0.0)

        # Tangent coordinates z_c of corner c move its frame coordinates by R_c z_c with
        # R_c[i, p] = frame_i · T_c[:, p]; so mode u vᵀ has r[c, p] = (R_cᵀ u)_p (G_c · v).
        r = np.empty((4, 6, len(area)))  # the four modes' r vectors over (corner, p)
        for c in range(3):
            Tc = Tt[:, :, self._corners[c, part]]  # (2 tangents, 3 xyz, k)
            for p in range(2):
                Rx, Ry = dot_columns(x, Tc[p]), dot_columns(y, Tc[p])  # R_c[:, p]
                Ru1, Ru2 = Rx * u1[0] + Ry * u1[1], Rx * u2[0] + Ry * u2[1]  # (R_cᵀ u)_p
                d1, d2 = Ru1 * Gv1[c], Ru2 * Gv2[c]
                o21, o12 = Ru2 * Gv1[c], Ru1 * Gv2[c]
                k = 2 * c + p
                r[0, k] = cos * d1 + sin * d2
                r[1, k] = cos * d2 - sin * d1
                r[2, k] = (o21 - o12) * np.sqrt(0.5)  # twist
                r[3, k] = (o21 + o12) * np.sqrt(0.5)  # flip
        np.einsum("qik,qjk->ijk", weights[:, None] * r, r, out=hessians)
        return value
