"""Multi-library wavelet network (DESIGN §Pipeline 5, the method's equation (1)).

``f(x) = Σ_j w_j Ψ_j((x − t_j) / d_j) + A·x + b`` with vector outputs sharing the hidden units.
Training: a library of candidate units (every family × several dilations × translations at
training inputs), orthogonal least squares forward selection of the best ``units`` across all
families (Chen, Cowan & Grant 1991), then Levenberg–Marquardt on weights, translations and
dilations with the analytic Jacobian. Inputs are scaled into the unit box first, so the
dilations are relative to the data's extent.
"""

import time
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg

from . import mother_wavelets
from .mother_wavelets import FAMILIES

DILATIONS = (0.5, 0.25, 0.125, 0.0625)  # candidate dilations, in units of the input box
MIN_DILATION, MAX_DILATION = 1e-3, 10.0  # LM keeps dilations in this range (input-box units)
MAX_TRANSLATIONS = 64  # candidate centres per dilation and family (farthest-point samples)
FAMILY_STARTS = 1  # single-family selections refined besides the multi-family one
BASELINE_FAMILIES = FAMILIES + ("gaussian",)  # "gaussian" is the RBF baseline, not a wavelet


def _unit(family, Z):
    if family == "gaussian":
        value = np.exp(-0.5 * np.sum(Z * Z, axis=-1))
        return value, -Z * value[..., None]
    return mother_wavelets.unit(family, Z)


def farthest_points(X, count, first=0):
    """Indices of ``count`` farthest-point samples of ``X`` (n, k), starting at ``first``."""
    X = np.asarray(X, dtype=np.float64)
    count = min(count, len(X))
    columns = [np.ascontiguousarray(column) for column in X.T]
    distance, to_next = np.empty(len(X)), np.empty(len(X))

    def distance_to(i, out):
        # Column by column, in place: 5x faster than np.linalg.norm(X - X[i], axis=1) and, for
        # k < 8 (where numpy sums a row in order), the same values bit for bit, so the same samples.
        out[:] = 0.0
        for column in columns:
            difference = column - column[i]
            difference *= difference
            out += difference
        return np.sqrt(out, out=out)

    chosen = [first]
    distance_to(first, distance)
    for _ in range(count - 1):  # count is small (tens to hundreds); each step is vectorized
        nxt = int(np.argmax(distance))
        chosen.append(nxt)
        np.minimum(distance, distance_to(nxt, to_next), out=distance)
    return np.array(chosen, dtype=np.int64)


@dataclass
class WaveletNetwork:
    families: list  # family name per hidden unit
    T: np.ndarray  # (u, k) translations, in the scaled input box
    D: np.ndarray  # (u,) dilations
    W: np.ndarray  # (u, m) weights
    A: np.ndarray  # (k, m) linear part
    b: np.ndarray  # (m,)
    lo: np.ndarray  # (k,) input box corner
    scale: float  # input box extent
    report: dict = field(default_factory=dict)

    def scaled(self, X):
        return (np.asarray(X, dtype=np.float64) - self.lo) / self.scale

    def hidden(self, Xs):
        """Unit outputs H (n, u) and their gradients in z, G (n, u, k), at scaled inputs."""
        n, k = Xs.shape
        H = np.empty((n, len(self.families)))
        G = np.empty((n, len(self.families), k))
        families = np.array(self.families)
        for family in dict.fromkeys(self.families):  # one evaluation per family, not per unit
            units = np.flatnonzero(families == family)
            H[:, units], G[:, units] = _unit(family, (Xs[:, None, :] - self.T[units]) / self.D[units, None])
        return H, G

    def __call__(self, X):
        """Outputs (n, m) at inputs ``X`` (n, k)."""
        return self.outputs(self.scaled(X))

    def outputs(self, Xs, H=None):
        """Outputs (n, m) at already scaled inputs (``H``: their unit outputs, if known)."""
        return (self.hidden(Xs)[0] if H is None else H) @ self.W + Xs @ self.A + self.b

    def parameters(self):
        return np.concatenate([self.W.ravel(), self.A.ravel(), self.b, self.T.ravel(), np.log(self.D)])

    def with_parameters(self, theta):
        u, m = self.W.shape
        k = self.A.shape[0]
        sizes = np.cumsum([u * m, k * m, m, u * k])
        W, A, b, T, s = np.split(theta, sizes)
        D = np.exp(np.clip(s, np.log(MIN_DILATION), np.log(MAX_DILATION)))
        return WaveletNetwork(self.families, T.reshape(u, k), D, W.reshape(u, m), A.reshape(k, m), b,
                              self.lo, self.scale, self.report)

    def jacobian(self, Xs, hidden=None):
        """Residual Jacobian d f / d θ, (n·m, parameters), rows ordered sample-major
        (``hidden``: ``self.hidden(Xs)``, if known)."""
        n, k = Xs.shape
        u, m = self.W.shape
        H, G = self.hidden(Xs) if hidden is None else hidden
        Z = (Xs[:, None, :] - self.T[None]) / self.D[None, :, None]  # (n, u, k)
        eye = np.eye(m)
        blocks = [np.einsum("nj,op->nojp", H, eye).reshape(n * m, u * m),
                  np.einsum("ni,op->noip", Xs, eye).reshape(n * m, k * m),
                  np.tile(eye, (n, 1)),
                  # t: dz/dt = −1/d; s = log d: dz/ds = −z
                  np.einsum("jo,nji->noji", self.W, -G / self.D[None, :, None]).reshape(n * m, u * k),
                  np.einsum("jo,nj->noj", self.W, -np.sum(G * Z, axis=2)).reshape(n * m, u)]
        return np.hstack(blocks)


def candidate_library(Xs, families, dilations=DILATIONS, translations=MAX_TRANSLATIONS):
    """Candidate units (family, t, d) and their outputs (n, c) at scaled inputs ``Xs``."""
    centres = Xs[farthest_points(Xs, translations)]
    specs, columns = [], []
    for family in families:
        for d in dilations:
            values = _unit(family, (Xs[:, None, :] - centres[None]) / d)[0]  # (n, centres)
            columns.append(values)
            specs += [(family, t, d) for t in centres]
    return specs, np.hstack(columns)


def orthogonal_least_squares(H, Y, linear, units):
    """Forward selection of ``units`` columns of ``H`` (n, c) for targets ``Y`` (n, m).

    ``linear`` (n, l) columns are always in the model (orthogonalized first). Each step picks
    the candidate with the largest error-reduction ratio summed over the outputs.

    Returns the chosen column indices and the fraction of ``Y``'s energy left unexplained.
    """
    Q, _ = np.linalg.qr(linear)
    Hp = H - Q @ (Q.T @ H)
    R = Y - Q @ (Q.T @ Y)
    energy = float(np.sum(Y * Y)) or 1.0
    original = np.maximum(np.sum(H * H, axis=0), 1e-300)
    chosen = []
    for _ in range(min(units, H.shape[1])):
        norms = np.sum(Hp * Hp, axis=0)
        usable = norms > 1e-10 * original
        gain = np.where(usable, np.sum((Hp.T @ R) ** 2, axis=1) / np.where(usable, norms, 1.0), -np.inf)
        gain[chosen] = -np.inf
        best = int(np.argmax(gain))
        if not np.isfinite(gain[best]):
            break
        q = Hp[:, best] / np.sqrt(norms[best])
        Hp -= np.outer(q, q @ Hp)
        R -= np.outer(q, q @ R)
        chosen.append(best)
    return chosen, float(np.sum(R * R)) / energy


def _linear_solve(H, Xs, Y):
    M = np.hstack([H, Xs, np.ones((len(Xs), 1))])
    coefficients = np.linalg.lstsq(M, Y, rcond=None)[0]
    u, k = H.shape[1], Xs.shape[1]
    return coefficients[:u], coefficients[u:u + k], coefficients[u + k]


def _validation_cost(network, held_out):
    if held_out is None:
        return 0.0
    Xv, Yv = held_out
    return float(np.sum((network.outputs(Xv) - Yv) ** 2))


def levenberg_marquardt(network, Xs, Y, iterations=60, tolerance=1e-7, held_out=None, patience=5, admissible=None):
    """Refine every parameter of ``network``; returns the network and the iterations used.

    With ``held_out`` scaled samples ``(Xv, Yv)``, the network returned is the one with the
    lowest held-out error, and training stops after ``patience`` steps without a new lowest.
    ``admissible``: callable(network) -> bool; a network it refuses is never returned (the
    start is taken to pass).
    """
    admissible = admissible or (lambda candidate: True)
    best, best_cost, since = network, _validation_cost(network, held_out), 0
    theta = network.parameters()
    hidden = network.hidden(Xs)
    residual = (network.outputs(Xs, hidden[0]) - Y).ravel()
    cost = float(residual @ residual)
    mu = 1e-3
    done = 0
    for done in range(1, iterations + 1):
        J = network.jacobian(Xs, hidden)
        g = J.T @ residual
        JTJ = J.T @ J
        diagonal = np.maximum(np.diag(JTJ), 1e-12)
        improved = False
        for _ in range(10):
            try:  # scipy's Cholesky: numpy's solve is 50x slower here on small systems (OpenBLAS threads)
                step = scipy.linalg.cho_solve(scipy.linalg.cho_factor(JTJ + mu * np.diag(diagonal)), -g)
            except np.linalg.LinAlgError:
                mu *= 10
                continue
            trial = network.with_parameters(theta + step)
            trial_hidden = trial.hidden(Xs)
            trial_residual = (trial.outputs(Xs, trial_hidden[0]) - Y).ravel()
            trial_cost = float(trial_residual @ trial_residual)
            if np.isfinite(trial_cost) and trial_cost < cost:
                gain = (cost - trial_cost) / max(cost, 1e-300)
                network, theta, hidden, residual, cost = trial, theta + step, trial_hidden, trial_residual, trial_cost
                mu = max(mu / 3, 1e-12)
                improved = True
                break
            mu *= 4
        if not improved or gain < tolerance:
            break
        if held_out is not None:
            cost_out = _validation_cost(network, held_out)
            lower = cost_out < best_cost and admissible(network)
            best, best_cost, since = (network, cost_out, 0) if lower else (best, best_cost, since + 1)
            if since >= patience:
                break
    if held_out is None and admissible(network):
        best = network
    return best, done


def _network_from(specs, chosen, H, Xs, Ys, lo, scale, k):
    picked = [specs[c] for c in chosen]
    network = WaveletNetwork([p[0] for p in picked], np.array([p[1] for p in picked]).reshape(len(picked), k),
                             np.array([p[2] for p in picked], dtype=np.float64), None, None, None, lo, scale)
    network.W, network.A, network.b = _linear_solve(H[:, chosen], Xs, Ys)
    return network


def fit_network(X, Y, units=15, families=FAMILIES, iterations=60, holdout=0.0, admissible=None):
    """Train a wavelet network mapping ``X`` (n, k) to ``Y`` (n, m).

    Several starts are refined by Levenberg–Marquardt and the better one kept: the OLS selection
    over the whole multi-family library, and the OLS selections within the ``FAMILY_STARTS`` single
    families that explain the data best. ``holdout``: fraction of the samples kept out of training (every
    k-th one) to choose how many selected units to keep, when to stop, and which start wins;
    for few scattered samples (a mesh's handles) this keeps the network from overfitting.
    ``admissible``: callable(network) -> bool, a test of the network away from the samples
    (a morph's warp must not fold the mesh); only networks that pass are kept, from the
    selected prefixes to the trained ones. The network without units is taken to pass.

    Returns
    -------
    WaveletNetwork with ``report``: units per family (the method's Table 2), rms error after
    selection and after Levenberg–Marquardt, iterations, seconds.
    """
    started = time.perf_counter()
    admissible = admissible or (lambda network: True)
    X = np.asarray(X, dtype=np.float64)
    Y = np.asarray(Y, dtype=np.float64)
    if Y.ndim == 1:
        Y = Y[:, None]
    if X.ndim != 2 or len(X) != len(Y) or len(X) < 2 or not (np.isfinite(X).all() and np.isfinite(Y).all()):
        raise ValueError(f"a wavelet network needs matching finite samples, got inputs {X.shape} and outputs {Y.shape}")
    unknown = sorted(set(families) - set(BASELINE_FAMILIES))
    if unknown:
        raise ValueError(f"unknown wavelet family '{unknown[0]}' (choose from {', '.join(FAMILIES)})")
    lo = X.min(axis=0)
    scale = float(np.max(X.max(axis=0) - lo)) or 1.0
    Xs_all = (X - lo) / scale
    out = np.zeros(len(X), dtype=bool)
    if holdout > 0 and len(X) >= 8:
        out[::max(int(round(1 / holdout)), 2)] = True
    Xs, Ys = Xs_all[~out], Y[~out]
    held_out = (Xs_all[out], Y[out]) if out.any() else None
    linear = np.hstack([Xs, np.ones((len(Xs), 1))])
    specs, H = candidate_library(Xs, families)
    family_of = np.array([spec[0] for spec in specs])

    def judged(network):  # the cost that picks prefixes and starts: held-out if any, else training
        if held_out is not None:
            return _validation_cost(network, held_out)
        return float(np.sum((network.outputs(Xs) - Ys) ** 2))

    def prefix(chosen, c):
        return _network_from(specs, chosen[:c], H, Xs, Ys, lo, scale, X.shape[1])

    def selection(columns):
        chosen, left = orthogonal_least_squares(H[:, columns], Ys, linear, units)
        chosen = [int(columns[c]) for c in chosen]
        if held_out is not None:  # the prefix that predicts held-out samples best
            order = sorted(range(len(chosen) + 1), key=lambda c: judged(prefix(chosen, c)))
        else:  # the longest
            order = range(len(chosen), -1, -1)
        return chosen[:next(c for c in order if c == 0 or admissible(prefix(chosen, c)))], left

    starts = [selection(np.arange(len(specs)))[0]]
    if len(families) > 1:
        per_family = sorted((selection(np.flatnonzero(family_of == f)) for f in families), key=lambda s: s[1])
        starts += [chosen for chosen, _ in per_family[:FAMILY_STARTS]]
    best = None
    for chosen in starts:
        network = _network_from(specs, chosen, H, Xs, Ys, lo, scale, X.shape[1])
        rms_selection = float(np.sqrt(np.mean((network(X) - Y) ** 2)))
        used = 0
        if iterations and chosen:
            network, used = levenberg_marquardt(network, Xs, Ys, iterations, held_out=held_out, admissible=admissible)
        cost = judged(network)
        if best is None or cost < best[0]:
            best = (cost, network, rms_selection, used)
    _, network, rms_selection, used = best
    network.report = {"units": len(network.families),
                      "units_per_family": {f: network.families.count(f) for f in families},
                      "candidates": len(specs), "rms_after_selection": rms_selection,
                      "rms": float(np.sqrt(np.mean((network(X) - Y) ** 2))), "iterations": used,
                      "seconds": time.perf_counter() - started}
    return network
