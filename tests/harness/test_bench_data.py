"""The benchmarks' meshes: the decimated armadillo the sequence speed goals are measured on."""

import numpy as np
import pytest

from addon.core.metrics import bbox_diagonal
from addon.core.validate import validate_mesh
from headless.bench.data import decimated, load


def test_decimating_gives_a_closed_genus_0_surface_of_exactly_the_asked_size_close_to_the_original(data):
    path = data("meshes", "armadillo.obj")
    V, F = decimated(path, 10_000)
    original, _ = load(path)
    assert V.shape == (10_000, 3) and len(F) == 2 * 10_000 - 4  # Euler: closed genus 0
    assert validate_mesh(V, F).accepted
    assert np.allclose(V.min(axis=0), original.min(axis=0), atol=0.01 * bbox_diagonal(original))
    assert np.allclose(V.max(axis=0), original.max(axis=0), atol=0.01 * bbox_diagonal(original))


def test_a_size_the_decimation_misses_is_refused_with_the_count_it_gave(data):
    with pytest.raises(ValueError, match=r"gave \d+ vertices, not 100$"):
        decimated(data("meshes", "armadillo.obj"), 100)
