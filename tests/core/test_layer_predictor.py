"""The sequence codec's linear layer predictor: its columns, coefficient steps and smoother by hand."""

import numpy as np
import pytest

from addon.core import layer_predictor as lp
from tests.shapes import icosphere, tetrahedron


@pytest.mark.parametrize("passes", [0, 2])
def test_prediction_is_its_design_columns_times_the_coefficients(passes):
    V, F = icosphere(1)
    rng = np.random.default_rng(3)
    layers = [V + 0.1 * rng.normal(size=V.shape) for _ in range(4)]
    target = layers[-1] + 0.3 * (layers[1] - layers[-1]) + 0.01 * rng.normal(size=V.shape)
    smoother = lp.Smoother(F, len(V), passes) if passes else None
    indices = [0, 1, 2, 3]
    quantized, prediction = lp.fit_predictor(indices, layers, target, 1e-3, smoother)
    assert quantized.shape == (3, 3 + 3 + 1 + bool(passes)) and quantized.dtype == np.int64
    differences = lp._differences(indices, layers, smoother)
    coefficients = quantized * lp.coefficient_steps(indices, layers, 1e-3, smoother)
    for channel in range(3):
        M = lp._design(layers[-1], differences, channel)
        expected = layers[-1][:, channel] + M @ coefficients[channel]
        np.testing.assert_allclose(prediction[:, channel], expected, rtol=0, atol=1e-12)
    if not passes:
        assert np.allclose(coefficients[:, 1], 0.3, atol=0.02)  # layer 1's weight, by construction
    np.testing.assert_array_equal(lp.apply_predictor(indices, layers, coefficients, smoother), prediction)


def test_coefficient_steps_by_hand():
    last = np.array([[3.0, 0.0, 4.0], [-3.0, 0.0, -4.0]])
    difference = np.array([[1.0, 2.0, 0.0], [-1.0, -2.0, 0.0]])
    steps = lp.coefficient_steps([0, 1], [last + difference, last], 0.1)
    ratio = lp.COEFFICIENT_STEP_RATIO
    # columns: the difference's channel (RMS 1, 2, 0: too weak, so coefficient 0), the last
    # layer's x, y, z (RMS 3, 0, 4) for every channel, and 1
    np.testing.assert_allclose(steps, ratio * 0.1 / np.array([[1, 3, np.inf, 4, 1], [2, 3, np.inf, 4, 1],
                                                                [np.inf, 3, np.inf, 4, 1]]), rtol=1e-15)


def test_rounding_the_coefficients_moves_the_prediction_by_less_than_their_share_of_a_step():
    rng = np.random.default_rng(5)
    layers = [rng.normal(size=(500, 3)) for _ in range(5)]
    target = layers[-1] + 0.37 * (layers[0] - layers[-1]) - 1.3 * (layers[2] - layers[-1])
    for step in (1e-2, 1e-4):
        quantized, prediction = lp.fit_predictor([0, 1, 2, 3, 4], layers, target, step)
        columns = quantized.shape[1]
        rms = np.sqrt(np.mean((prediction - target) ** 2, axis=0))
        assert (rms <= columns * lp.COEFFICIENT_STEP_RATIO / 2 * step).all()
        assert (rms > 0).any()  # the weights are not multiples of the steps


def test_quantized_coefficients_do_not_depend_on_the_scale():
    """The steps follow each column's RMS: the same motion at 1000 times the size and step
    gives the same integers."""
    rng = np.random.default_rng(6)
    layers = [rng.normal(size=(300, 3)) for _ in range(4)]
    target = layers[-1] + 0.5 * (layers[1] - layers[-1]) + 0.01 * rng.normal(size=(300, 3))
    small, _ = lp.fit_predictor([0, 1, 2, 3], layers, target, 1e-3)
    large, _ = lp.fit_predictor([0, 1, 2, 3], [1000 * layer for layer in layers], 1000 * target, 1.0)
    assert np.abs(small).max() > 100
    np.testing.assert_array_equal(small, large)


def test_repeated_and_still_references_are_predicted_within_the_coefficients_rounding():
    """Still layers make the predictor's columns repeat or vanish; the fit must not blow up."""
    rng = np.random.default_rng(4)
    rest, moved = rng.normal(size=(80, 3)), rng.normal(size=(80, 3))
    layers = [rest, moved, moved, rest]  # one zero column, two equal ones
    step = 1e-3
    bound = 6 * lp.COEFFICIENT_STEP_RATIO / 2 * step  # 6 columns
    coefficients, prediction = lp.fit_predictor([0, 1, 2, 3], layers, moved, step)
    assert np.sqrt(np.mean((prediction - moved) ** 2)) < bound
    coefficients, prediction = lp.fit_predictor([0, 3], layers, rest, step)
    np.testing.assert_array_equal(coefficients, 0)  # rest is the last reference: nothing to add
    assert np.abs(prediction - rest).max() < 1e-12


def test_one_smoothing_pass_is_the_mean_of_the_edge_neighbours():
    V, F = tetrahedron()
    F = np.vstack([F, [[0, 1, 2]]])  # a repeated face adds no edge weight
    X = np.column_stack([np.arange(4.0), np.ones(4), np.zeros(4)])
    X = np.vstack([X, [[7.0, 8.0, 9.0]]])  # vertex 4 has no edge: it keeps its value
    smoother = lp.Smoother(F, 5, passes=1)
    smoothed = smoother(0, X)
    np.testing.assert_allclose(smoothed[:4, 0], [(6 - i) / 3 for i in range(4)])
    np.testing.assert_allclose(smoothed[:4, 1], 1.0)  # constants stay
    np.testing.assert_array_equal(smoothed[4], X[4])
    assert smoother(0, None) is smoothed  # each layer is smoothed once
    smoother.keep_only([1])
    assert smoother.layers == {}
