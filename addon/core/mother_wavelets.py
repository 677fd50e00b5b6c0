"""Mother wavelets of the multi-library wavelet network, each with its analytic derivative.

Every family is a 1D profile ``ψ(u)`` with ``ψ'(u)``; a unit on ``k``-dimensional inputs is the
separable product ``Ψ(z) = Π_i ψ(z_i)`` of ``z = (x − t) / d``. The families:

- ``mexican_hat``: ``(1 − u²) e^{−u²/2}`` (second derivative of a Gaussian, negated).
- ``slog1``: ``σ(u+1) − σ(u+3) − σ(u−3) + σ(u−1)`` with the logistic ``σ(s) = 1 / (1 + e^{−s})``,
  i.e. ``1/(1+e^{−u−1}) − 1/(1+e^{−u−3}) − 1/(1+e^{−u+3}) + 1/(1+e^{−u+1})``: a sum of shifted
  logistic steps, with zero mean.
- ``polywog1``: ``u e^{−u²/2}`` (first derivative of a Gaussian, negated).
- ``beta1``, ``beta2``, ``beta3``: the first, second and third derivatives of the Beta function
  ``β(u) = ((u − x0)/(xc − x0))^p ((x1 − u)/(x1 − xc))^q`` on ``[x0, x1] = [−1, 1]`` (zero outside)
  with ``p = q = BETA_POWER = 6`` (so ``xc = 0`` and ``β(u) = (1 − u²)^6``), scaled so the peak
  magnitude on ``[−1, 1]`` is 1. ``p = q = 6 > 3`` keeps every derivative used continuous.
"""

import numpy as np
from numpy.polynomial import polynomial as P

BETA_POWER = 6
FAMILIES = ("mexican_hat", "slog1", "polywog1", "beta1", "beta2", "beta3")


def _sigmoid(s):
    return 0.5 * (1.0 + np.tanh(0.5 * s))  # overflow-free logistic


def _slog1(u):
    value, slope = np.zeros_like(u), np.zeros_like(u)
    for shift, sign in ((1.0, 1.0), (3.0, -1.0), (-3.0, -1.0), (-1.0, 1.0)):
        step = _sigmoid(u + shift)
        value += sign * step
        slope += sign * step * (1 - step)
    return value, slope


def _gaussian_family(polynomial):
    """``p(u) e^{−u²/2}`` and its derivative ``(p'(u) − u p(u)) e^{−u²/2}``."""
    derivative = P.polysub(P.polyder(polynomial), P.polymulx(polynomial))

    def profile(u):
        g = np.exp(-0.5 * u * u)
        return P.polyval(u, polynomial) * g, P.polyval(u, derivative) * g

    return profile


def _beta_family(order):
    base = P.polypow([1.0, 0.0, -1.0], BETA_POWER)  # (1 − u²)^p
    value = P.polyder(base, order)
    grid = np.linspace(-1, 1, 4001)
    scale = 1.0 / np.abs(P.polyval(grid, value)).max()
    value = value * scale
    slope = P.polyder(value)

    def profile(u):
        inside = np.abs(u) < 1.0
        u = np.where(inside, u, 0.0)  # far outside, the degree-12 polynomial would overflow
        return np.where(inside, P.polyval(u, value), 0.0), np.where(inside, P.polyval(u, slope), 0.0)

    return profile


_PROFILES = {
    "mexican_hat": _gaussian_family([1.0, 0.0, -1.0]),
    "slog1": _slog1,
    "polywog1": _gaussian_family([0.0, 1.0]),
    "beta1": _beta_family(1),
    "beta2": _beta_family(2),
    "beta3": _beta_family(3),
}


def profile(family, u):
    """``ψ(u)`` and ``ψ'(u)`` of one family, elementwise."""
    return _PROFILES[family](np.asarray(u, dtype=np.float64))


def unit(family, Z):
    """A separable unit on scaled inputs ``Z`` (..., k): values (...,) and gradients (..., k) in ``z``."""
    value, slope = profile(family, Z)
    # ∂Ψ/∂z_i = ψ'(z_i) · Π_{l≠i} ψ(z_l): products before and after i, no division by ψ = 0
    before = np.ones_like(value)
    after = np.ones_like(value)
    before[..., 1:] = np.cumprod(value[..., :-1], axis=-1)
    after[..., :-1] = np.cumprod(value[..., :0:-1], axis=-1)[..., ::-1]
    return before[..., -1] * value[..., -1], slope * (before * after)
