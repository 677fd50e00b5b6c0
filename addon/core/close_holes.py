"""Temporary closing of boundary loops, so an open genus-0 mesh can be parameterized."""

import numpy as np

from . import topology


def close_holes(V, F):
    """Close every boundary loop with a fan around a new vertex at the loop's centroid.

    The added vertices come after the original ones, so ``V_closed[:len(V)]`` is ``V`` and
    callers drop them again with ``[:len(V)]`` before anything reaches an output.

    Parameters
    ----------
    V : (n, 3) float
    F : (m, 3) int

    Returns
    -------
    V_closed : (n + loops, 3) float64
    F_closed : (m + boundary_edges, 3) int64
        The fan triangle of boundary half-edge ``a → b`` is ``(b, a, centre)``, which keeps
        the orientation consistent with the face that owns ``a → b``.
    """
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64)
    n = len(V)
    B, loop = topology.boundary_loops(n, F)
    if len(B) == 0:
        return V.copy(), F.copy()
    loops = int(loop.max()) + 1
    sums = np.zeros((loops, 3))
    np.add.at(sums, loop, V[B[:, 0]])
    centres = sums / np.bincount(loop, minlength=loops)[:, None]
    fans = np.stack([B[:, 1], B[:, 0], n + loop], axis=1)
    return np.vstack([V, centres]), np.vstack([F, fans])


def fill_matrix(n, F_closed):
    """Sparse ``E`` (loops, n) with ``V_closed[n:] = E @ V`` for any layer ``V`` (n, 3).

    The fan centres of :func:`close_holes` are loop centroids, a linear function of the
    original vertices, so any layer of a sequence gets its centres from the same matrix.
    """
    import scipy.sparse as sp

    F_closed = np.asarray(F_closed, dtype=np.int64)
    fans = F_closed[F_closed[:, 2] >= n]
    loops = int(fans[:, 2].max()) - n + 1 if len(fans) else 0
    E = sp.csr_matrix((np.ones(len(fans)), (fans[:, 2] - n, fans[:, 1])), shape=(loops, n))
    counts = np.asarray(E.sum(axis=1)).ravel()
    return sp.diags(1.0 / np.maximum(counts, 1)) @ E
