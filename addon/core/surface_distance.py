"""Distances between two triangle surfaces from area-uniform samples (DESIGN §Metrics)."""

import numpy as np
from scipy.spatial import cKDTree

from .metrics import bbox_diagonal
from .vector import cross

CANDIDATES = 16  # triangles (nearest centroids) searched per sample point
CHUNK = 1 << 15


def sample_surface(V, F, count, seed=0):
    """``count`` points spread uniformly by area over the triangles ``F``, (count, 3)."""
    V = np.asarray(V, dtype=np.float64)
    area = 0.5 * np.linalg.norm(cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]]), axis=1)
    rng = np.random.default_rng(seed)
    total = area.sum()
    # A collapsed surface (a very coarse layer can be a point) has no area to weight by.
    tri = rng.choice(len(F), size=count, p=area / total if total > 0 and np.isfinite(total) else None)
    r1, r2 = np.sqrt(rng.random(count)), rng.random(count)
    a, b, c = V[F[tri, 0]], V[F[tri, 1]], V[F[tri, 2]]
    return (1 - r1)[:, None] * a + (r1 * (1 - r2))[:, None] * b + (r1 * r2)[:, None] * c


def closest_points_on_triangles(P, A, B, C):
    """Closest point to each ``P`` on triangle ``(A, B, C)``; all arrays (k, 3) (Ericson §5.1.5)."""
    ab, ac, ap = B - A, C - A, P - A
    d1, d2 = np.sum(ab * ap, 1), np.sum(ac * ap, 1)
    bp = P - B
    d3, d4 = np.sum(ab * bp, 1), np.sum(ac * bp, 1)
    cp = P - C
    d5, d6 = np.sum(ab * cp, 1), np.sum(ac * cp, 1)
    va, vb, vc = d3 * d6 - d5 * d4, d5 * d2 - d1 * d6, d1 * d4 - d3 * d2
    with np.errstate(divide="ignore", invalid="ignore"):
        denominator = va + vb + vc
        result = A + ab * (vb / denominator)[:, None] + ac * (vc / denominator)[:, None]
        # Later assignments win, in the reverse of Ericson's order of tests.
        edge_bc = (va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0)
        t = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        result = np.where(edge_bc[:, None], B + (C - B) * t[:, None], result)
        edge_ac = (vb <= 0) & (d2 >= 0) & (d6 <= 0)
        result = np.where(edge_ac[:, None], A + ac * (d2 / (d2 - d6))[:, None], result)
        result = np.where(((d6 >= 0) & (d5 <= d6))[:, None], C, result)
        edge_ab = (vc <= 0) & (d1 >= 0) & (d3 <= 0)
        result = np.where(edge_ab[:, None], A + ab * (d1 / (d1 - d3))[:, None], result)
        result = np.where(((d3 >= 0) & (d4 <= d3))[:, None], B, result)
        result = np.where(((d1 <= 0) & (d2 <= 0))[:, None], A, result)
    degenerate = ~np.isfinite(result).all(axis=1)  # zero-area triangles: nearest of their corners
    if degenerate.any():
        corners = np.stack([A[degenerate], B[degenerate], C[degenerate]], axis=1)
        nearest = np.argmin(np.linalg.norm(corners - P[degenerate][:, None], axis=2), axis=1)
        result[degenerate] = corners[np.arange(len(nearest)), nearest]
    return result


def point_to_surface(P, V, F):
    """Distance from each point ``P`` (k, 3) to the surface ``V``, ``F``, (k,).

    The exact point–triangle distance, over the triangles whose centroids are nearest.
    """
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64)
    tree = cKDTree(V[F].mean(axis=1))
    k = min(CANDIDATES, len(F))
    distance = np.empty(len(P))
    for start in range(0, len(P), CHUNK):
        part = P[start:start + CHUNK]
        tri = tree.query(part, k=k)[1].reshape(-1, k).ravel()
        repeated = np.repeat(part, k, axis=0)
        closest = closest_points_on_triangles(repeated, V[F[tri, 0]], V[F[tri, 1]], V[F[tri, 2]])
        distance[start:start + CHUNK] = np.linalg.norm(closest - repeated, axis=1).reshape(-1, k).min(axis=1)
    return distance


def surface_error(V_a, F_a, V_b, F_b, samples=100_000, seed=0):
    """Symmetric RMS and Hausdorff distance between two surfaces, divided by ``d`` of ``V_a``.

    Returns
    -------
    dict with ``rms_over_d``, ``hausdorff_over_d``, ``surface_psnr = 20·log10(d / rms)`` and
    ``samples`` (per surface).
    """
    d = bbox_diagonal(V_a)
    ab = point_to_surface(sample_surface(V_a, F_a, samples, seed), V_b, F_b)
    ba = point_to_surface(sample_surface(V_b, F_b, samples, seed + 1), V_a, F_a)
    both = np.concatenate([ab, ba])
    rms = float(np.sqrt(np.mean(both ** 2)))
    return {"rms_over_d": rms / d, "hausdorff_over_d": float(both.max()) / d,
            "surface_psnr": float(20 * np.log10(d / rms)) if rms > 0 else float("inf"), "samples": samples}
