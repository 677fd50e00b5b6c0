"""Direct solves with symmetric positive definite sparse matrices (Laplacians with pinned rows)."""

import scipy.sparse.linalg as spla


def spd_solver(A):
    """``solve(b)`` for the symmetric positive definite sparse ``A`` (k, k); ``b`` is (k,) or (k, r).

    SuperLU in symmetric mode: a minimum-degree ordering of ``A + Aᵀ`` and diagonal pivots,
    which an SPD matrix never needs to leave. On mesh Laplacians that halves the fill of the
    default (column) ordering and factorizes 2–3× faster (measured on Tutte systems: 50k
    vertices 0.49 → 0.22 s, 250k vertices 5.7 → 2.2 s).
    """
    return spla.splu(A.tocsc(), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                     options={"SymmetricMode": True}).solve
