"""How good a spherical map is: flips, coverage, area and angle distortion."""

import numpy as np

from .vector import cross


def spherical_triangle_areas(S, F):
    """Signed spherical areas (solid angles) of the triangles ``F`` on unit positions ``S``.

    Uses ``tan(E/2) = det(a,b,c) / (1 + a·b + b·c + c·a)``; negative for clockwise triangles.

    Returns
    -------
    E : (m,) float64, summing to ``4π`` for a map that covers the sphere once.
    """
    a, b, c = S[F[:, 0]], S[F[:, 1]], S[F[:, 2]]
    det = np.einsum("ij,ij->i", a, cross(b, c))
    denominator = 1 + np.einsum("ij,ij->i", a, b) + np.einsum("ij,ij->i", b, c) + np.einsum("ij,ij->i", c, a)
    return 2 * np.arctan2(det, denominator)


def triangle_angles(P, F):
    """Corner angles of the flat triangles ``P[F]``, ``(m, 3)`` radians (corner k at ``F[:, k]``)."""
    a, b, c = P[F[:, 0]], P[F[:, 1]], P[F[:, 2]]

    def angle(p, q, r):
        u, v = q - p, r - p
        return np.arctan2(np.linalg.norm(cross(u, v), axis=1), np.einsum("ij,ij->i", u, v))

    return np.stack([angle(a, b, c), angle(b, c, a), angle(c, a, b)], axis=1)


def map_quality(V, F, S):
    """Quality figures of the spherical map ``S`` (n, 3) of the mesh ``V`` (n, 3), ``F`` (m, 3).

    Returns
    -------
    dict
        ``flips``: triangles with ``det(a, b, c) ≤ 0``; ``total_area``: signed spherical area
        (``4π`` when the map covers the sphere once); ``area_ratio_p{1,5,50,95,99}``, min and max
        of ``(A_sphere/4π) / (A_mesh/ΣA_mesh)``; ``within_4x``: fraction of triangles whose ratio
        lies in ``[1/4, 4]``; ``angle_distortion_mean/max_deg``: corner angle differences between
        the mesh triangles and the flat triangles on the sphere.
    """
    V = np.asarray(V, dtype=np.float64)
    S = np.asarray(S, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64)
    a, b, c = S[F[:, 0]], S[F[:, 1]], S[F[:, 2]]
    det = np.einsum("ij,ij->i", a, cross(b, c))
    E = spherical_triangle_areas(S, F)
    mesh_area = 0.5 * np.linalg.norm(cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]]), axis=1)
    ratio = (E / (4 * np.pi)) / (mesh_area / mesh_area.sum())
    angles = np.abs(triangle_angles(S, F) - triangle_angles(V, F))
    positive = np.where(ratio > 0, ratio, np.nan)
    pct = np.nanpercentile(positive, [1, 5, 50, 95, 99]) if np.isfinite(positive).any() else [np.nan] * 5
    return {
        "flips": int(np.sum(det <= 0)),
        "total_area": float(E.sum()),
        "area_error": float(abs(E.sum() - 4 * np.pi)),
        "area_ratio_min": float(ratio.min()),
        "area_ratio_p1": float(pct[0]), "area_ratio_p5": float(pct[1]), "area_ratio_p50": float(pct[2]),
        "area_ratio_p95": float(pct[3]), "area_ratio_p99": float(pct[4]),
        "area_ratio_max": float(ratio.max()),
        "within_4x": float(np.mean((ratio >= 0.25) & (ratio <= 4.0))),
        "angle_distortion_mean_deg": float(np.degrees(angles.mean())),
        "angle_distortion_max_deg": float(np.degrees(angles.max())),
    }
