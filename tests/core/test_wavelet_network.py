"""Mother wavelets, the wavelet network's selection and training, on hand-checkable cases."""

import numpy as np
import pytest
import scipy.integrate

from addon.core import mother_wavelets as mw
from addon.core.wavelet_network import farthest_points, fit_network, orthogonal_least_squares


@pytest.mark.parametrize("family", mw.FAMILIES)
def test_analytic_derivatives_match_finite_differences(family):
    u = np.linspace(-2.5, 2.5, 401)
    value, slope = mw.profile(family, u)
    h = 1e-6
    numeric = (mw.profile(family, u + h)[0] - mw.profile(family, u - h)[0]) / (2 * h)
    assert np.abs(numeric - slope).max() < 1e-6 * max(1.0, np.abs(slope).max())


@pytest.mark.parametrize("family", mw.FAMILIES)
def test_every_mother_wavelet_has_zero_mean(family):
    u = np.linspace(-30, 30, 600001)
    assert abs(scipy.integrate.trapezoid(mw.profile(family, u)[0], u)) < 1e-6


def test_beta_wavelets_vanish_outside_their_support_and_peak_at_one():
    for family in ("beta1", "beta2", "beta3"):
        value, slope = mw.profile(family, np.array([-1.5, -1.0, 1.0, 3.0]))
        assert not value.any() and not slope.any()
        assert np.abs(mw.profile(family, np.linspace(-1, 1, 2001))[0]).max() == pytest.approx(1.0, abs=1e-3)
    # β1 = d/du (1 − u²)^6 = −12u (1 − u²)^5 (scaled): odd, negative for u > 0
    value = mw.profile("beta1", np.array([-0.3, 0.3]))[0]
    assert value[0] == pytest.approx(-value[1]) and value[1] < 0


def test_separable_unit_gradient():
    Z = np.random.default_rng(0).normal(size=(50, 3))
    value, gradient = mw.unit("mexican_hat", Z)
    h = 1e-6
    for i in range(3):
        step = np.zeros(3)
        step[i] = h
        numeric = (mw.unit("mexican_hat", Z + step)[0] - mw.unit("mexican_hat", Z - step)[0]) / (2 * h)
        np.testing.assert_allclose(gradient[:, i], numeric, atol=1e-7)


def test_jacobian_is_exact():
    rng = np.random.default_rng(1)
    X = rng.uniform(-1, 1, (60, 2))
    Y = np.column_stack([np.sin(3 * X[:, 0]), X[:, 0] * X[:, 1]])
    network = fit_network(X, Y, units=6, iterations=0)
    Xs, theta = network.scaled(X), network.parameters()
    J = network.jacobian(Xs)
    numeric = np.empty_like(J)
    for p in range(len(theta)):
        step = np.zeros_like(theta)
        step[p] = 1e-6
        numeric[:, p] = ((network.with_parameters(theta + step)(X) - network.with_parameters(theta - step)(X)) / 2e-6).ravel()
    assert np.abs(J - numeric).max() < 1e-5 * np.abs(J).max()


def test_ols_picks_the_column_that_generated_the_data():
    rng = np.random.default_rng(2)
    H = rng.normal(size=(100, 40))
    Y = 3 * H[:, [17]] - 0.5 * H[:, [4]]
    chosen, left = orthogonal_least_squares(H, Y, np.ones((100, 1)), 2)
    assert sorted(chosen) == [4, 17] and left < 1e-20


def test_a_function_that_is_one_mexican_hat_is_learned_exactly():
    x = np.linspace(0, 1, 120)[:, None]
    y = 2.0 * mw.profile("mexican_hat", (x[:, 0] - 0.4) / 0.125)[0] + 0.3 * x[:, 0] - 1.0
    network = fit_network(x, y, units=1)
    assert network.families == ["mexican_hat"] and network.report["rms"] < 1e-8


def test_lm_improves_on_selection_and_the_report_counts_units():
    rng = np.random.default_rng(3)
    X = rng.uniform(-1, 1, (200, 3))
    Y = np.column_stack([np.sin(2 * X[:, 0]) * X[:, 1], np.exp(-X[:, 2] ** 2), X[:, 0] * X[:, 1] * X[:, 2]])
    network = fit_network(X, Y, units=15)
    report = network.report
    assert report["rms"] < 0.5 * report["rms_after_selection"]
    assert sum(report["units_per_family"].values()) == report["units"] == 15 and report["iterations"] > 0


def test_holdout_keeps_a_network_of_few_samples_from_overfitting():
    rng = np.random.default_rng(4)
    X = rng.uniform(0, 1, (24, 3))
    Y = X @ np.array([[1.0], [2.0], [-1.0]]) + 0.5  # affine: no unit is worth keeping
    network = fit_network(X, Y, units=15, holdout=0.25)
    Xt = rng.uniform(0, 1, (500, 3))
    assert np.abs(network(Xt) - (Xt @ np.array([[1.0], [2.0], [-1.0]]) + 0.5)).max() < 1e-6


def test_a_network_the_caller_refuses_is_never_returned():
    rng = np.random.default_rng(6)
    X = rng.uniform(-1, 1, (300, 3))
    Y = np.column_stack([np.sin(2 * X[:, 0]) * X[:, 1], np.exp(-X[:, 2] ** 2), X[:, 0] * X[:, 1] * X[:, 2]])
    seen = []

    def at_most_four_units(network):
        seen.append(len(network.families))
        return len(network.families) <= 4

    network = fit_network(X, Y, units=15, admissible=at_most_four_units)
    assert network.report["units"] == 4 and max(seen) > 4  # the longest prefix that passes, then trained
    assert fit_network(X, Y, units=15, admissible=lambda candidate: False).report["units"] == 0


def test_bad_samples_are_refused():
    with pytest.raises(ValueError, match="matching finite samples"):
        fit_network(np.zeros((5, 2)), np.zeros((4, 1)))
    with pytest.raises(ValueError, match="unknown wavelet family"):
        fit_network(np.random.rand(10, 1), np.random.rand(10), families=("morlet",))


def test_farthest_points_spread_out():
    X = np.array([[0.0, 0], [0.1, 0], [1, 0], [0, 1], [1, 1]])
    assert sorted(farthest_points(X, 4).tolist()) == [0, 2, 3, 4]


@pytest.mark.parametrize("k", [1, 2, 3, 7])
def test_farthest_points_are_those_of_the_plain_definition(k):
    """Sample by sample the argmax of the distance to the chosen set (regenerated model layers rely on the same picks)."""
    X = np.random.default_rng(k).normal(size=(2000, k))
    chosen = [5]
    for _ in range(59):
        nearest = np.min(np.linalg.norm(X[:, None, :] - X[chosen][None], axis=2), axis=1)
        chosen.append(int(np.argmax(nearest)))
    assert farthest_points(X, 60, first=5).tolist() == chosen
