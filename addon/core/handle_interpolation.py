"""A smooth correction field from values at a few handle vertices (format version 12).

An elastic motion (the elastic cow's jiggle) is not an as-rigid-as-possible edit of the rest
pose, but what a layer's linear prediction misses is smooth over the surface. So a handle
layer may instead be predicted as the linear prediction plus the field that interpolates
values at the handles: the polyharmonic radial basis function ``φ(r) = r`` (biharmonic in 3D)
over the group's rest positions, with an affine term,

    f(x) = Σ_j w_j ‖x − p_j‖ + a + B x,    f(p_j) = v_j,    Σ_j w_j = 0,  Σ_j w_j p_j = 0,

which is the smoothest interpolant in the sense of the thin-plate energy and reproduces any
affine field exactly. The ``(c + 4)`` square system is factorized once per group and the
kernel matrix ``Φ`` (n, c) kept, so a layer costs one small solve and one (n, c) product; no
sparse factorization, so a decoder spends milliseconds where Laplacian editing factorizes a
bi-Laplacian (0.17 s on the armadillo).

The encoder picks the handle values by least squares over a sample of the layer's vertices
(:meth:`HandleInterpolation.fit`) rather than reading the error at the handles: the field
then follows the whole layer, not 1–8 % of its noisy vertices.
"""

import warnings

import numpy as np
import scipy.linalg as sla
from scipy.spatial.distance import cdist

MAX_HANDLES = 1024  # the (c + 4)² factorization: at most ~0.1 s
MAX_KERNEL_ENTRIES = 1 << 22  # n·c: Φ is at most 32 MiB of float64
MAX_WORK = 1 << 31  # layers · n · c: the (n, c) products of a stream's interpolated layers, about a second
FIT_ROWS_PER_HANDLE = 16  # the encoder's least squares samples about this many vertices a handle


def size_problem(n, c, layers=1):
    """Why a decoder would not interpolate ``c`` handles over ``n`` vertices for ``layers``
    layers, or None."""
    if c > MAX_HANDLES or n * c > MAX_KERNEL_ENTRIES or layers * n * c > MAX_WORK:
        return (f"interpolating {c} handles over {n} vertices in {layers} layers passes the limits "
                f"({MAX_HANDLES} handles, {MAX_KERNEL_ENTRIES} vertex-handle pairs, {MAX_WORK} in all layers)")
    return None


class HandleInterpolation:
    """The interpolation system of the rest positions ``rest`` (n, 3) and ``handles`` (c,).

    Raises ValueError when the system is out of bounds (:func:`size_problem`) or singular
    (handles at one point, or all in one plane, which the affine term cannot tell apart);
    ``strict``: also when it is nearly so (a pivot below 1e-10 of the largest), the test an
    encoder makes before offering it, so that decoders, which refuse only a zero pivot, never
    meet a knife edge.
    """

    def __init__(self, rest, handles, strict=False):
        rest = np.asarray(rest, dtype=np.float64)
        handles = np.asarray(handles, dtype=np.int64)
        problem = size_problem(len(rest), len(handles))
        if problem:
            raise ValueError(problem)
        points = rest[handles]
        c = len(handles)
        self.kernel = _distances(rest, points)  # Φ (n, c)
        self.affine = np.column_stack([np.ones(len(rest)), rest])  # (n, 4)
        system = np.zeros((c + 4, c + 4))
        system[:c, :c] = self.kernel[handles]
        system[:c, c:] = self.affine[handles]
        system[c:, :c] = self.affine[handles].T
        if not np.isfinite(system).all():
            raise ValueError("the handles' rest positions are not finite")
        with np.errstate(all="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore", sla.LinAlgWarning)  # a zero pivot is refused just below
            self.lu = sla.lu_factor(system, check_finite=False)
        pivots = np.abs(np.diag(self.lu[0]))
        if not (np.isfinite(pivots).all() and pivots.min() > (1e-10 * pivots.max() if strict else 0.0)):
            raise ValueError("the handles cannot be interpolated (they coincide or lie in one plane)")
        self.c, self.handles = c, handles
        self._basis = None

    def field(self, values):
        """The interpolating field (n, 3) of ``values`` (c, 3) at the handles."""
        rhs = np.zeros((self.c + 4, 3))
        rhs[:self.c] = values
        weights = sla.lu_solve(self.lu, rhs, check_finite=False)
        return self.kernel @ weights[:self.c] + self.affine @ weights[self.c:]

    def fit(self, errors):
        """Handle values (c, 3) whose field is nearest ``errors`` (n, 3) in least squares over
        about ``FIT_ROWS_PER_HANDLE`` vertices a handle (every k-th vertex, and the handles).
        Every vertex would cost n·c² (0.12 s on the armadillo at 1 %) for a slightly closer fit
        (armadillo bend: 35,097 against 37,318 bytes, its encode 27.7 → 19.0 layers/s)."""
        if self._basis is None:  # the sampled rows of the fields of unit values, and their normal equations
            n = len(self.kernel)
            rows = np.union1d(self.handles, np.arange(0, n, max(1, n // (FIT_ROWS_PER_HANDLE * self.c))))
            inverse = sla.lu_solve(self.lu, np.eye(self.c + 4)[:, :self.c], check_finite=False)
            basis = self.kernel[rows] @ inverse[:self.c] + self.affine[rows] @ inverse[self.c:]
            try:
                self._basis = rows, basis, sla.cho_factor(basis.T @ basis, check_finite=False)
            except np.linalg.LinAlgError:  # nearly dependent fields: the values at the handles
                self._basis = rows, basis, None
        rows, basis, normal = self._basis
        if normal is None:
            return errors[self.handles]
        return sla.cho_solve(normal, basis.T @ errors[rows], check_finite=False)


def _distances(X, P):
    """‖x_i − p_j‖ (n, c), each from its coordinate differences in plain C arithmetic (no BLAS
    product, which rounds differently on other machines, and no ‖x‖² − 2x·p + ‖p‖², which
    cancels for near points)."""
    return cdist(X, P)
