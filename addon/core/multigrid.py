"""Smoothed-aggregation multigrid as a preconditioner of conjugate gradients, for large
symmetric positive definite Laplacians (a mesh Laplacian with some rows pinned).

A direct factorization of a surface mesh's Laplacian grows like n^1.5 whatever the ordering
(planar separators); one multigrid-preconditioned CG solve grows like n: every level is a
few sparse products, each level has about a tenth of the unknowns of the one above, and the
iteration count hardly moves with n.

Set-up per level: the strong connections (``|a_ij| ≥ θ·√(a_ii a_jj)``), aggregates grown
around a distance-2 maximal independent set of them (Luby's random-key rounds, so no loop
over vertices), a piecewise-constant prolongator smoothed by one damped Jacobi step, and the
Galerkin coarse matrix ``Pᵀ A P``. The cycle is a symmetric V-cycle with damped Jacobi
smoothing, so the preconditioner stays symmetric positive definite.
"""

import numpy as np
import scipy.sparse as sp

from .sparse_spd import spd_solver

WORTH_IT_ABOVE = 60_000  # unknowns above which one solve beats a factorization (the scale
# bench's Tutte systems: 0.9–1.05 of its time at 50k unknowns, 0.62 at 250k)
COARSEST = 1500  # unknowns at or below which a level is solved directly
STRENGTH = 0.08  # θ of the strong-connection test
SWEEPS = 2  # damped Jacobi sweeps before and after each coarse correction


def _neighbour_max(G, values):
    """Per row of the pattern ``G`` (CSR), the largest ``values`` over its columns; -inf if none."""
    gathered = np.append(values[G.indices], -np.inf)  # the sentinel keeps reduceat in range
    best = np.maximum.reduceat(gathered, G.indptr[:-1])
    best[np.diff(G.indptr) == 0] = -np.inf
    return best


def _strong_graph(A, theta=STRENGTH):
    """The symmetric pattern (CSR, no diagonal) of ``A``'s strong off-diagonal entries."""
    C = A.tocoo()
    d = np.abs(A.diagonal())
    strong = (C.row != C.col) & (np.abs(C.data) >= theta * np.sqrt(d[C.row] * d[C.col]))
    G = sp.csr_matrix((np.ones(int(strong.sum())), (C.row[strong], C.col[strong])), shape=A.shape)
    G.sum_duplicates()
    return G


def aggregate(G, seed=0):
    """Aggregate index per unknown (n,) and the aggregate count, from the strong graph ``G``.

    Roots form a maximal independent set of ``G²`` (random keys: a node whose key is the
    largest undecided one within two steps becomes a root); each root takes its neighbours,
    then nodes still left join a neighbour's aggregate; isolated nodes are their own.
    """
    n = G.shape[0]
    key = np.random.default_rng(seed).permutation(n).astype(np.float64)
    node_of_key = np.argsort(key)
    undecided = np.ones(n, dtype=bool)
    root = np.zeros(n, dtype=bool)
    while undecided.any():
        competing = np.where(undecided, key, -np.inf)
        within_one = np.maximum(competing, _neighbour_max(G, competing))
        within_two = np.maximum(within_one, _neighbour_max(G, within_one))
        new = undecided & (competing == within_two)
        root |= new
        marked = new.astype(np.float64)
        near = np.maximum(marked, _neighbour_max(G, marked))
        near = np.maximum(near, _neighbour_max(G, near))
        undecided &= near <= 0
    label = np.full(n, -1, dtype=np.int64)
    label[root] = np.arange(int(root.sum()))
    while True:
        assigned_key = np.where(label >= 0, key, -np.inf)
        best = _neighbour_max(G, assigned_key)
        joins = (label < 0) & np.isfinite(best)
        if not joins.any():
            break
        label[joins] = label[node_of_key[best[joins].astype(np.int64)]]
    alone = label < 0
    count = int(root.sum())
    label[alone] = count + np.arange(int(alone.sum()))
    return label, count + int(alone.sum())


def _jacobi_radius(A, dinv, steps=15, seed=0):
    """An estimate of the spectral radius of ``D⁻¹A`` (power iteration, slightly inflated)."""
    x = np.random.default_rng(seed).standard_normal(A.shape[0])
    radius = 1.0
    for _ in range(steps):
        y = dinv * (A @ x)
        radius = float(np.sqrt(np.einsum("i,i", y, y) / np.einsum("i,i", x, x)))
        x = y
    return 1.05 * radius


class _Level:
    """One level of the hierarchy: ``A`` (k, k), its Jacobi smoother and the prolongator ``P``
    (k, count) smoothed from the aggregates ``label`` (k,) in ``0 … count-1``, with ``R = Pᵀ``."""

    def __init__(self, A, label, count):
        self.A = A
        self.dinv = 1.0 / A.diagonal()
        self.omega = 4.0 / (3.0 * _jacobi_radius(A, self.dinv))
        n = A.shape[0]
        tentative = sp.csr_matrix((np.ones(n), (np.arange(n), label)), shape=(n, count))
        self.P = (tentative - sp.diags(self.omega * self.dinv) @ (A @ tentative)).tocsr()
        self.R = self.P.T.tocsr()

    def smooth(self, b, x=None):
        """``SWEEPS`` damped Jacobi sweeps on ``A x = b`` from ``x`` (zero if None)."""
        scaled = self.omega * (self.dinv[:, None] if b.ndim == 2 else self.dinv)
        sweeps = SWEEPS
        if x is None:
            x, sweeps = scaled * b, sweeps - 1
        for _ in range(sweeps):
            residual = b - self.A @ x
            residual *= scaled
            x += residual
        return x


def one_solve(A, B):
    """``A⁻¹ B`` for the SPD sparse ``A`` (k, k), ``B`` (k,) or (k, r), by whichever of a
    factorization and multigrid CG is faster at ``A``'s size (a solver reused for many
    right-hand sides should factorize: :func:`sparse_spd.spd_solver`)."""
    if A.shape[0] > WORTH_IT_ABOVE:
        return MultigridSolver(A).solve(B)
    return spd_solver(A)(B)


class MultigridSolver:
    """``solve(b)`` for the SPD sparse ``A`` (k, k); ``b`` is (k,) or (k, r).

    CG preconditioned by one V-cycle, to a relative residual of ``tolerance`` per column;
    when that is not reached in ``max_iterations`` the system is factorized instead.
    """

    def __init__(self, A, tolerance=1e-12, max_iterations=200):
        self.A = sp.csr_matrix(A)
        self.tolerance, self.max_iterations = tolerance, max_iterations
        self.levels = []
        coarse = self.A
        while coarse.shape[0] > COARSEST:
            label, count = aggregate(_strong_graph(coarse))
            if count > 0.7 * coarse.shape[0]:  # barely coarsens: solve it directly
                break
            level = _Level(coarse, label, count)
            self.levels.append(level)
            coarse = (level.R @ coarse @ level.P).tocsr()
        self.coarse_solve = spd_solver(coarse)
        self.iterations = 0

    def precondition(self, b, depth=0):
        """One V-cycle from level ``depth`` on ``b`` (k,) or (k, r): an approximation of ``A⁻¹ b``."""
        if depth == len(self.levels):
            return self.coarse_solve(b)
        level = self.levels[depth]
        x = level.smooth(b)
        x += level.P @ self.precondition(level.R @ (b - level.A @ x), depth + 1)
        return level.smooth(b, x)

    def solve(self, b):
        b = np.asarray(b, dtype=np.float64)
        column = b.ndim == 1
        B = b[:, None] if column else b
        X = np.zeros_like(B)
        r = B.copy()
        # Dot products by einsum, not BLAS, whose sums depend on its thread count: the same
        # map whatever OPENBLAS_NUM_THREADS says.
        limit = self.tolerance ** 2 * np.einsum("ij,ij->j", B, B)
        z = self.precondition(r)
        p = z.copy()
        rz = np.einsum("ij,ij->j", r, z)
        for self.iterations in range(1, self.max_iterations + 1):
            Ap = self.A @ p
            pAp = np.einsum("ij,ij->j", p, Ap)
            alpha = np.divide(rz, pAp, out=np.zeros_like(rz), where=pAp > 0)
            X += alpha * p
            r -= alpha * Ap
            if np.all(np.einsum("ij,ij->j", r, r) <= limit):
                break
            z = self.precondition(r)
            rz_next = np.einsum("ij,ij->j", r, z)
            beta = np.divide(rz_next, rz, out=np.zeros_like(rz), where=rz > 0)
            rz = rz_next
            p = z + beta * p
        else:
            X = spd_solver(self.A)(B)
        return X[:, 0] if column else X
