"""The linear predictor of an inter layer from the decoded layers before it (DESIGN §Pipeline 6).

``P_c = L_c + Σ_j α_j (D_j,c − L_c) + β·L + γ``, channel by channel, with ``L`` the most recent
reference layer and ``D_j`` the others (or their smoothed versions, :class:`Smoother`). The
encoder fits α, β, γ by least squares against the true layer (:func:`fit_predictor`) and sends
them as integers in steps both sides derive from the reference layers
(:func:`coefficient_steps`); the decoder applies them (:func:`apply_predictor`).
"""

import numpy as np
import scipy.sparse as sp

from .topology import vertex_adjacency

COEFFICIENT_STEP_RATIO = 0.125  # a predictor coefficient's rounding moves the prediction ≤ 1/16 step RMS per column
MAX_COEFFICIENT = 2 ** 31 - 1  # quantized coefficients fit an integer block
STEP_SAMPLE = 1024  # vertices (about) whose RMS sets the coefficient steps


class Smoother:
    """Decoded layers averaged over their edge neighbours ``passes`` times, each layer once.

    A decoded layer carries its quantizer's noise, white across vertices; the predictor's
    differences between layers would extrapolate that noise into the next layer, whose residual
    then has to cancel it. Their smoothed versions keep the motion and drop most of the noise
    (elastic cow at 58 dB, order-0 entropy of the residuals: 5.4 → 4.2 bits per vertex).
    """

    def __init__(self, faces, n, passes):
        A = vertex_adjacency(n, faces)
        degree = np.asarray(A.sum(axis=1)).ravel()
        isolated = degree == 0  # a vertex with no edge keeps its value
        self.average = (sp.diags(1.0 / np.where(isolated, 1.0, degree)) @ A + sp.diags(isolated.astype(np.float64))).tocsr()
        self.passes = passes
        self.layers = {}

    def __call__(self, j, layer):
        """Smoothed layer ``j`` (n, 3), from ``layer`` the first time it is asked for."""
        if j not in self.layers:
            for _ in range(self.passes):
                layer = self.average @ layer
            self.layers[j] = layer
        return self.layers[j]

    def keep_only(self, indices):
        """Forget the layers no later prediction can use."""
        for j in set(self.layers) - set(indices):
            del self.layers[j]


def _differences(indices, layers, smoother):
    """The arrays (n, 3) the predictor weighs for reference layers ``indices`` (group layer
    first, most recent ``L`` last) of ``layers``: each other layer's difference to ``L`` or,
    with a ``smoother``, the smoothed differences plus one more, the group layer's detail
    (its difference to ``L`` less the smoothed one)."""
    last = layers[indices[-1]]
    if smoother is None:
        return [layers[j] - last for j in indices[:-1]]
    smooth_last = smoother(indices[-1], last)
    group = indices[0]
    differences = [smoother(j, layers[j]) - smooth_last for j in indices[:-1]]
    return differences + [layers[group] - last - (smoother(group, layers[group]) - smooth_last)]


def _design(last, differences, channel):
    """Columns (n, p), Fortran order, of the channel's predictor: the differences, the last
    reference's xyz, 1."""
    r = len(differences)
    M = np.empty((len(last), r + 4), order="F")
    for j, difference in enumerate(differences):
        M[:, j] = difference[:, channel]
    M[:, r:r + 3] = last
    M[:, r + 3] = 1.0
    return M


def _least_squares(M, y):
    """Minimum-norm least-squares ``x`` (p,) of ``M x ≈ y`` for a thin (n, p) ``M``, through
    the normal equations of the unit-norm columns and an eigendecomposition that drops
    directions 1e9 times weaker than the strongest (repeated or still layers make ``M``
    rank-deficient). The prediction's error from squaring the conditioning is cond·ε·|y|,
    far below the f32 rounding of the coefficients; 4-5× faster than LAPACK's thin QR or SVD
    at these shapes."""
    scale = np.sqrt(np.einsum("ij,ij->j", M, M))
    scale[scale == 0] = 1.0
    M = M / scale
    strength, basis = np.linalg.eigh(M.T @ M)
    kept = strength > 1e-18 * strength[-1]
    basis = basis[:, kept]
    # Mᵀy through einsum, not BLAS: OpenBLAS splits this long reduction over its threads for
    # some widths, which made the stream depend on how many it has.
    return basis @ ((basis.T @ np.einsum("ij,i->j", M, y)) / strength[kept]) / scale


def coefficient_steps(indices, layers, step, smoother=None):
    """Quantizer steps (3, p) of the coefficients (format version 10) of the predictor from the
    reference layers ``indices`` of ``layers`` (smoothed with a ``smoother``), one per
    :func:`_design` column: ``COEFFICIENT_STEP_RATIO · step`` over the column's RMS, so
    rounding a coefficient moves the prediction by about half that ratio of a step RMS at
    most, whatever its column's scale; 0 for a column too weak to matter (its coefficient is
    0). The RMS is taken over every ``⌈n / STEP_SAMPLE⌉``-th vertex (hence "about"): the
    decoder pays for it on every layer (armadillo, every vertex: 3.4 ms a layer, its decode
    206 → 129 layers/s)."""
    rows = slice(None, None, -(-len(layers[indices[-1]]) // STEP_SAMPLE))
    sampled = np.stack([layers[j][rows] for j in indices])  # by position in ``indices``
    smoothed = None if smoother is None else np.stack([smoother(j, layers[j])[rows] for j in indices])
    positions = range(len(indices))
    arrays = np.stack(_differences(positions, sampled, smoother and (lambda i, _: smoothed[i])) + [sampled[-1]])
    rms = np.sqrt(np.einsum("kij,kij->kj", arrays, arrays) / sampled.shape[1])
    r = len(arrays) - 1
    columns = np.ones((3, r + 4))
    columns[:, :r] = rms[:r].T
    columns[:, r:r + 3] = rms[r]  # every channel weighs the same xyz of the last layer
    steps = np.zeros_like(columns)
    strong = columns > 1e-9 * step
    steps[strong] = COEFFICIENT_STEP_RATIO * step / columns[strong]
    return steps


def fit_predictor(indices, layers, target, step, smoother=None):
    """Integer coefficients (3, p) of the predictor of ``target`` (n, 3) from the reference
    layers ``indices`` of ``layers`` (smoothed with a ``smoother``) in steps of
    :func:`coefficient_steps`, and the prediction (n, 3) they give."""
    last = layers[indices[-1]]
    differences = _differences(indices, layers, smoother)
    exact = np.array([_least_squares(_design(last, differences, c), target[:, c] - last[:, c]) for c in range(3)])
    steps = coefficient_steps(indices, layers, step, smoother)
    quantized = np.zeros(exact.shape)
    np.divide(exact, steps, out=quantized, where=steps > 0)
    quantized = np.clip(np.rint(quantized), -MAX_COEFFICIENT, MAX_COEFFICIENT).astype(np.int64)
    return quantized, apply_predictor(indices, layers, quantized * steps, smoother)


def best_predictor(indices, decoded, smoother, target, step):
    """``(coefficients, prediction, smoothed)``: the predictor on the raw reference layers or,
    when a ``smoother`` is given and it leaves less error, the one on smoothed references.
    Both are needed: smoothing drops quantizer noise, but only raw layers can repeat an
    earlier pose (within the coefficients' rounding)."""
    coefficients, prediction = fit_predictor(indices, decoded, target, step)
    if smoother is None:
        return coefficients, prediction, False
    smoother.keep_only(indices)
    smooth_coefficients, smooth_prediction = fit_predictor(indices, decoded, target, step, smoother)
    if np.sum((target - smooth_prediction) ** 2) < np.sum((target - prediction) ** 2):
        return smooth_coefficients, smooth_prediction, True
    return coefficients, prediction, False


def apply_predictor(indices, layers, coefficients, smoother=None):
    """The prediction (n, 3) of ``coefficients`` (3, p) from the reference layers
    ``indices`` of ``layers``, as :func:`_design`'s columns would give it, without building
    the differences (the decoder's main cost): each term is a layer or a smoothed layer times
    a (3, 3) matrix (a channel-wise broadcast over rows of 3 is 3× slower)."""
    x = coefficients.astype(np.float64)
    r = x.shape[1] - 4
    weights, affine, offset = x[:, :r], x[:, r:r + 3].T, x[:, r + 3]
    last, group = indices[-1], indices[0]
    if smoother is None:
        prediction = layers[last] @ (np.diag(1.0 - weights.sum(axis=1)) + affine)
        prediction += offset
        for j, weight in zip(indices[:-1], weights.T):
            prediction += layers[j] @ np.diag(weight)
        return prediction
    detail = weights[:, -1]
    smooth = {j: np.zeros(3) for j in indices}  # the weight of each smoothed layer
    for j, weight in zip(indices[:-1], weights[:, :-1].T):
        smooth[j] += weight
        smooth[last] -= weight
    smooth[last] += detail
    smooth[group] -= detail
    prediction = layers[last] @ (np.diag(1.0 - detail) + affine)
    prediction += offset
    prediction += layers[group] @ np.diag(detail)
    for j, weight in smooth.items():
        prediction += smoother(j, layers[j]) @ np.diag(weight)
    return prediction
