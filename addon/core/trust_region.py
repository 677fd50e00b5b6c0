"""Riemannian trust-region minimization on the product of unit spheres (one per vertex).

Each iteration builds the quadratic model of the energy in the tangent planes (projected
Newton Hessian plus the sphere's curvature term), solves the trust-region subproblem with
preconditioned Steihaug–Toint conjugate gradients, retracts by normalization, and grows or
shrinks the radius by the ratio of actual to predicted decrease. A step that would flip a
spherical triangle has infinite energy and is rejected, so every iterate stays bijective.
"""

import time
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from .threads import chunks, thread_map
from .vector import corner_columns, cross, cross_columns, dot, dot_columns


@dataclass
class TrustRegionReport:
    iterations: int = 0
    rejected_steps: int = 0
    cg_iterations: int = 0
    energy_start: float = 0.0
    energy: float = 0.0
    gradient_norm: float = 0.0
    seconds: float = 0.0
    stop_reason: str = ""
    energy_history: list = field(default_factory=list)
    radius_history: list = field(default_factory=list)
    relief: dict = field(default_factory=dict)  # what ``after_cut`` reported, summed (see minimize_on_spheres)


def tangent_bases(S):
    """Two orthonormal tangent vectors per unit vector ``S`` (n, 3) → (n, 3), (n, 3)."""
    helper = np.where((np.abs(S[:, 0]) < 0.9)[:, None], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0])
    t1 = helper - np.einsum("ij,ij->i", helper, S)[:, None] * S
    t1 /= np.linalg.norm(t1, axis=1, keepdims=True)
    return t1, cross(S, t1)


class _TangentHessianPattern:
    """Sparsity of the 2n × 2n tangent Hessian, computed once; assembly is then a bincount.

    The pattern is found on vertex pairs (9 per triangle, one CSR conversion) and each pair's
    2 × 2 block is laid out in CSR: block row ``i`` with ``k`` blocks fills scalar rows ``2i``
    and ``2i + 1``, ``2k`` entries each, starting at ``4 · blocks before row i``.
    """

    def __init__(self, F, n):
        F = np.asarray(F)
        m = len(F)
        rows = np.repeat(F, 3, axis=1).ravel()  # corner pairs (a, a), (a, b), (a, c), (b, a) …
        cols = np.tile(F, (1, 3)).ravel()
        # The distinct pairs in row-major order, from a CSR conversion (a counting sort by row)
        # rather than sorting all 9m pair keys.
        blocks = sp.csr_matrix((np.ones(len(rows), dtype=np.int8), (rows, cols)), shape=(n, n))
        blocks.sum_duplicates()
        block_indptr = blocks.indptr.astype(np.int64)
        block_row = np.repeat(np.arange(n), np.diff(block_indptr))
        block_col = blocks.indices.astype(np.int64)
        keys = block_row * n + block_col
        pair_slot = np.searchsorted(keys, rows * n + cols)
        start = 4 * block_indptr[block_row]  # first scalar entry of each block's row pair
        width = 2 * (block_indptr[block_row + 1] - block_indptr[block_row])  # entries per scalar row
        within = 2 * (np.arange(len(keys)) - block_indptr[block_row])

        def position(block, p, q):
            return start[block] + p * width[block] + within[block] + q

        self.indices = np.empty(4 * len(keys), dtype=np.int32)
        for p in range(2):
            for q in range(2):
                self.indices[position(np.arange(len(keys)), p, q)] = 2 * block_col + q
        self.indptr = np.empty(2 * n + 1, dtype=np.int64)
        self.indptr[0:-1:2] = 4 * block_indptr[:-1]
        self.indptr[1::2] = 4 * block_indptr[:-1] + 2 * np.diff(block_indptr)
        self.indptr[-1] = 4 * len(keys)
        # The Hessian entry (2a + p, 2b + q) of a triangle sits in its pair (a, b)'s block.
        # position(pair, p, q) for every (m, 3, 2, 3, 2) entry, built in one array: on a large
        # mesh each fresh temporary of that size costs more in page faults than in arithmetic.
        pair_start = (start + within)[pair_slot].reshape(m, 3, 1, 3, 1)
        pair_width = width[pair_slot].reshape(m, 3, 1, 3, 1)
        slot = np.empty((m, 3, 2, 3, 2), dtype=np.int64)
        slot[:, :, 0] = pair_start[:, :, 0]
        slot[:, :, 1] = pair_start[:, :, 0] + pair_width[:, :, 0]
        slot[..., 1] += 1
        self.slot = slot.reshape(m, 36).T.ravel()  # the energy's (6, 6, m) layout
        diagonal_block = np.searchsorted(keys, np.arange(n) * (n + 1))
        self.diagonal = np.stack([position(diagonal_block, 0, 0), position(diagonal_block, 1, 1)], axis=1).ravel()
        self.size = 2 * n
        self.nnz = 4 * len(keys)

    def assemble(self, hessians, diagonal_extra):
        """CSR matrix from per-triangle (6, 6, m) blocks plus ``diagonal_extra`` (2n,)."""
        data = np.bincount(self.slot, weights=hessians.ravel(), minlength=self.nnz)
        data[self.diagonal] += diagonal_extra
        return sp.csr_matrix((data, self.indices, self.indptr), shape=(self.size, self.size))


FLIP_MARGIN = 0.9  # fraction of the way to the first flip that a step may go
SQUEEZED = 2.0  # a cut step squeezes the triangles whose flip times are within this factor of the first
CG_TOLERANCE = 0.1  # inexact Newton: relative residual, in the preconditioner norm


def flip_times(S, D, F):
    """Per triangle (m,), the smallest ``t > 0`` at which it turns over on the path ``S + t·D``
    (rows renormalized), or ``inf``.

    Normalizing the rows does not change the sign of ``det(a, b, c)``, so the flip times of
    the retracted path are the roots of a cubic in ``t`` per triangle.
    """
    St, Dt, corners = (np.ascontiguousarray(A.T) for A in (S, D, F))

    def chunk_times(part):
        a, b, c = corner_columns(St, corners[:, part])
        da, db, dc = corner_columns(Dt, corners[:, part])
        bc, ca, ab = cross_columns(b, c), cross_columns(c, a), cross_columns(a, b)
        dbdc, dcda, dadb = cross_columns(db, dc), cross_columns(dc, da), cross_columns(da, db)
        c0 = dot_columns(a, bc)  # det(a + t·da, b + t·db, c + t·dc) = c0 + c1 t + c2 t² + c3 t³
        c1 = dot_columns(da, bc) + dot_columns(db, ca) + dot_columns(dc, ab)
        c2 = dot_columns(a, dbdc) + dot_columns(b, dcda) + dot_columns(c, dadb)
        c3 = dot_columns(da, dbdc)
        times = np.full(len(c0), np.inf)
        # A triangle with c0 > |c1| + |c2| + |c3| cannot reach zero for t in [0, 1].
        risky = np.flatnonzero(c0 <= np.abs(c1) + np.abs(c2) + np.abs(c3))
        if len(risky):
            times[risky] = smallest_positive_roots(np.stack([c3[risky], c2[risky], c1[risky], c0[risky]], axis=1))
        return times

    return np.concatenate(thread_map(chunk_times, chunks(len(F))) or [np.zeros(0)])


def smallest_positive_roots(coefficients):
    """Smallest real root > 0 of each cubic ``k₃t³ + k₂t² + k₁t + k₀`` (rows of (r, 4)); inf if none."""
    scale = np.abs(coefficients).max(axis=1, keepdims=True)
    scale[scale == 0] = 1.0
    k3, k2, k1, k0 = (coefficients / scale).T
    result = np.full(len(k0), np.inf)
    cubic = np.abs(k3) > 1e-12
    if cubic.any():
        companion = np.zeros((int(cubic.sum()), 3, 3))
        companion[:, 0, :] = -np.stack([k2[cubic], k1[cubic], k0[cubic]], axis=1) / k3[cubic, None]
        companion[:, 1, 0] = companion[:, 2, 1] = 1.0
        roots = np.linalg.eigvals(companion)
        real = np.abs(roots.imag) <= 1e-9 * (1 + np.abs(roots.real))
        result[cubic] = np.where(real & (roots.real > 0), roots.real, np.inf).min(axis=1)
    rest = ~cubic
    if rest.any():  # quadratic or linear
        A, B, C = k2[rest], k1[rest], k0[rest]
        disc = B * B - 4 * A * C
        with np.errstate(divide="ignore", invalid="ignore"):
            sq = np.sqrt(np.where(disc >= 0, disc, np.nan))
            quad = np.stack([(-B - sq) / (2 * A), (-B + sq) / (2 * A)], axis=1)
            lin = np.where(B != 0, -C / B, np.inf)
        candidates = np.where(np.abs(A)[:, None] > 1e-12, quad, lin[:, None])
        candidates = np.where(np.isfinite(candidates) & (candidates > 0), candidates, np.inf)
        result[rest] = candidates.min(axis=1)
    return result


class VertexBlockPreconditioner:
    """Block Jacobi on the 2n × 2n tangent Hessian: each vertex's 2 × 2 block, inverted in
    closed form. Against the plain diagonal it couples a vertex's two tangent directions, which
    anisotropic triangles make matter (horse: 84 → 67 iterations, 3,857 → 2,691 CG steps). A
    block that is not clearly positive definite falls back to its positive diagonal."""

    def __init__(self, H):
        d = H.diagonal()
        a, c, b = d[0::2], d[1::2], H.diagonal(1)[0::2]
        definite = (a > 0) & (c > 0) & (a * c - b * b > 1e-12 * a * c)
        self.a = np.where(definite, a, np.where(a > 0, a, 1.0))
        self.c = np.where(definite, c, np.where(c > 0, c, 1.0))
        self.b = np.where(definite, b, 0.0)
        det = self.a * self.c - self.b * self.b
        self.inverse = (self.c / det, -self.b / det, self.a / det)
        self._cross = np.empty_like(a)

    def _times(self, blocks, v, out=None):
        (a, b, c), x, y = blocks, v[0::2], v[1::2]
        out = np.empty_like(v) if out is None else out
        cross = np.multiply(b, y, out=self._cross)  # a kept buffer: see steihaug_cg
        np.multiply(a, x, out=out[0::2])
        out[0::2] += cross
        np.multiply(b, x, out=cross)
        np.multiply(c, y, out=out[1::2])
        out[1::2] += cross  # b·x + c·y, the same sum as in either order
        return out

    def apply(self, v):
        """``M v`` for a tangent vector (2n,)."""
        return self._times((self.a, self.b, self.c), v)

    def solve(self, v, out=None):
        """``M⁻¹ v`` (into ``out``, which must not be ``v``, if given)."""
        return self._times(self.inverse, v, out)


def steihaug_cg(H, g, radius, M, max_iterations, tolerance):
    """Approximately minimize ``gᵀz + ½zᵀHz`` subject to ``‖z‖_M ≤ radius`` for the preconditioner
    ``M`` (a :class:`VertexBlockPreconditioner`).

    The M-norms of the iterate and the direction follow CG's recurrences (Conn, Gould and Toint,
    Trust-Region Methods, §7.5), so each iteration applies ``H`` once and ``M⁻¹`` once.
    Returns the step, the number of CG iterations and whether the step reached the boundary.
    """
    z = np.zeros_like(g)
    r = g.copy()
    y = M.solve(r)
    d = -y
    ry = dot(r, y)
    ry0 = ry
    zMz, zMd, dMd = 0.0, 0.0, ry  # zᵀMz, zᵀMd, dᵀMd

    def to_boundary():
        tau = (-zMd + np.sqrt(max(zMd * zMd + dMd * (radius ** 2 - zMz), 0.0))) / dMd
        return z + tau * d

    # The vectors are updated in place: on the horse's 97k-long ones, a new array for every
    # operation cost more than the Hessian product.
    scaled = np.empty_like(g)
    for iteration in range(max_iterations):
        Hd = H @ d
        curvature = dot(d, Hd)
        if curvature <= 0:
            return to_boundary(), iteration + 1, True
        alpha = ry / curvature
        zMz_next = zMz + 2 * alpha * zMd + alpha * alpha * dMd
        if zMz_next >= radius ** 2:
            return to_boundary(), iteration + 1, True
        z += np.multiply(alpha, d, out=scaled)
        r += np.multiply(alpha, Hd, out=scaled)
        M.solve(r, out=y)
        ry_next = dot(r, y)
        if ry_next <= tolerance ** 2 * ry0:  # residual in the preconditioner's norm
            return z, iteration + 1, False
        beta = ry_next / ry
        zMz, zMd, dMd = zMz_next, beta * (zMd + alpha * dMd), ry_next + beta * beta * dMd
        d *= beta
        d -= y  # −y + β·d
        ry = ry_next
    return z, max_iterations, False


def _hold(H, held):
    """``H`` (2n, 2n) CSR with the rows and columns of ``held`` (2n,) bool replaced by the identity's."""
    H = H.tocoo()
    keep = ~(held[H.row] | held[H.col])
    index = np.flatnonzero(held)
    return sp.csr_matrix((np.r_[H.data[keep], np.ones(len(index))], (np.r_[H.row[keep], index], np.r_[H.col[keep], index])),
                         shape=H.shape)


def minimize_on_spheres(energy, S, max_iterations=60, time_limit=None, relative_tolerance=1e-6,
                        cg_iterations=60, progress=None, movable=None, after_cut=None):
    """Minimize ``energy`` over unit positions, starting from a feasible ``S`` (n, 3).

    Parameters
    ----------
    energy : object with ``F``, ``value(S)`` and ``derivatives(S)`` (see distortion_energy)
    S : (n, 3) float
        Starting positions on the unit sphere; must be feasible (finite energy).
    max_iterations : int
    time_limit : float or None
        Seconds after which the best iterate so far is returned.
    relative_tolerance : float
        Stop when an accepted step lowers the energy by less than this fraction.
    progress : callable(iteration, energy) or None
    movable : (n,) bool or None
        The vertices that may move (all when None); the others keep their positions.
    after_cut : callable(S, triangles) -> (S, energy gain, figures) or None
        Called after each accepted step that the flip limit cut short, with the triangles
        (k,) it squeezed (flip times within ``SQUEEZED`` of the first): it may move them to
        lower the energy (see :class:`hot_spots.SqueezeRelief`); the ``figures`` dict is summed
        into the report's ``relief``.

    Returns
    -------
    S : (n, 3) float64, report : TrustRegionReport
    """
    started = time.perf_counter()
    S = np.array(S, dtype=np.float64)
    report = TrustRegionReport()
    T = np.stack(tangent_bases(S), axis=2)
    value, gradient, hessians = energy.derivatives(S, T)  # hessians: reused as the buffer below
    if not np.isfinite(energy.value(S)):
        raise ValueError("trust-region start is not feasible (flipped or degenerate triangles)")
    report.energy_start = value
    pattern = _TangentHessianPattern(energy.F, len(S))
    radius = None
    small_steps = 0
    for iteration in range(max_iterations):
        g = np.einsum("nd,ndk->nk", gradient, T).ravel()
        # Riemannian Hessian on the sphere: add -(s·∇E) on each tangent plane (kept PSD).
        curvature = np.maximum(-np.einsum("ij,ij->i", S, gradient), 0.0)
        H = pattern.assemble(hessians, np.repeat(curvature, 2))
        if movable is not None:  # held vertices: zero gradient, identity Hessian rows, so CG keeps them at 0
            held = np.repeat(~movable, 2)
            g[held] = 0.0
            H = _hold(H, held)
        M = VertexBlockPreconditioner(H)
        report.gradient_norm = np.sqrt(dot(g, M.solve(g)))
        if radius is None:  # first step: the full Newton step, limited only by flips
            radius = np.inf
        while True:
            z, cg, on_boundary = steihaug_cg(H, g, radius, M, cg_iterations, CG_TOLERANCE)
            report.cg_iterations += cg
            D = np.einsum("nik,nk->ni", T, z.reshape(-1, 2))
            times = flip_times(S, D, energy.F)
            first = float(np.min(times, initial=np.inf))
            limit = min(1.0, FLIP_MARGIN * first)
            z = z * limit
            D = np.einsum("nik,nk->ni", T, z.reshape(-1, 2))
            predicted = -(dot(g, z) + 0.5 * dot(z, H @ z))
            trial = S + D
            trial /= np.linalg.norm(trial, axis=1, keepdims=True)
            if movable is not None:
                trial[~movable] = S[~movable]  # exactly: re-normalizing moves a unit vector's last bit
            trial_value = energy.value(trial)
            rho = (value - trial_value) / predicted if predicted > 0 else -1.0
            step = np.sqrt(dot(z, M.apply(z)))
            if rho < 0.25:
                radius = 0.25 * min(step, radius)
            elif rho > 0.75 and on_boundary:
                radius = 2.0 * radius
            if rho > 0.05 or radius < 1e-14 * (1 + report.gradient_norm):
                break
            report.rejected_steps += 1
        report.radius_history.append(float(radius))
        if rho <= 0.05:
            report.stop_reason = "trust radius collapsed"
            break
        S = trial
        if after_cut is not None and limit < 1.0:
            S, gain, figures = after_cut(S, np.flatnonzero(times <= SQUEEZED * first))
            trial_value -= gain
            for key, amount in figures.items():
                report.relief[key] = report.relief.get(key, 0) + amount
        decrease = (value - trial_value) / value
        T = np.stack(tangent_bases(S), axis=2)
        value, gradient, hessians = energy.derivatives(S, T, hessians)
        report.iterations = iteration + 1
        report.energy_history.append(value)
        if progress is not None:
            progress(iteration, value)
        small_steps = small_steps + 1 if decrease < relative_tolerance else 0
        if small_steps >= 2:
            report.stop_reason = "converged"
            break
        if time_limit is not None and time.perf_counter() - started > time_limit:
            report.stop_reason = "time limit"
            break
    else:
        report.stop_reason = "iteration limit"
    report.energy = value
    report.seconds = time.perf_counter() - started
    return S, report
