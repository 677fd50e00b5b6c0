import numpy as np
import pytest

from addon.core import handle_interpolation as hi
from tests.shapes import icosphere


@pytest.fixture(scope="module")
def sphere():
    V, _ = icosphere(3)
    handles = np.arange(0, len(V), 23)
    return V * [2.0, 1.0, 0.5], handles


def test_the_field_takes_the_values_at_the_handles(sphere):
    V, handles = sphere
    values = np.random.default_rng(0).normal(size=(len(handles), 3))
    field = hi.HandleInterpolation(V, handles).field(values)
    np.testing.assert_allclose(field[handles], values, atol=1e-10)


def test_an_affine_field_is_reproduced_everywhere_and_fitted_exactly(sphere):
    V, handles = sphere
    A, b = np.array([[1.0, 2.0, 0.0], [0.5, -1.0, 3.0], [0.0, 0.2, 1.0]]), np.array([0.3, -0.1, 2.0])
    affine = V @ A + b
    interpolation = hi.HandleInterpolation(V, handles)
    np.testing.assert_allclose(interpolation.field(affine[handles]), affine, atol=1e-10)
    np.testing.assert_allclose(interpolation.fit(affine), affine[handles], atol=1e-9)


def test_the_fit_follows_every_vertex_not_only_the_handles(sphere):
    V, handles = sphere
    rng = np.random.default_rng(1)
    smooth = np.column_stack([np.sin(V[:, 0]), np.cos(V[:, 1]), V[:, 2] ** 2])
    noisy = smooth + np.where(np.isin(np.arange(len(V)), handles)[:, None], rng.normal(scale=0.05, size=V.shape), 0)
    interpolation = hi.HandleInterpolation(V, handles)
    sampled = interpolation.field(noisy[handles])  # takes the handles' noise
    fitted = interpolation.field(interpolation.fit(noisy))
    assert np.sqrt(np.mean((fitted - smooth) ** 2)) < 0.5 * np.sqrt(np.mean((sampled - smooth) ** 2))


def test_handles_in_one_plane_or_at_one_point_are_refused():
    grid = np.stack(np.meshgrid(np.arange(5.0), np.arange(5.0)), axis=-1).reshape(-1, 2)
    flat = np.column_stack([grid, np.zeros(len(grid))])  # the affine term cannot tell z from 0
    with pytest.raises(ValueError, match="one plane"):
        hi.HandleInterpolation(flat, np.arange(len(flat)))
    V, _ = icosphere(1)
    twice = np.vstack([V, V[:1]])  # a handle on another handle's position
    hi.HandleInterpolation(twice, np.arange(len(V)))
    with pytest.raises(ValueError, match="coincide"):
        hi.HandleInterpolation(twice, np.arange(len(twice)))


def test_the_size_bounds():
    assert hi.size_problem(10_000, 400) is None
    assert "limits" in hi.size_problem(10_000, hi.MAX_HANDLES + 1)
    assert "limits" in hi.size_problem(hi.MAX_KERNEL_ENTRIES // 100 + 1, 100)
    assert hi.size_problem(4096, 1024, hi.MAX_WORK // (4096 * 1024)) is None
    assert "in all layers" in hi.size_problem(4096, 1024, hi.MAX_WORK // (4096 * 1024) + 1)
    with pytest.raises(ValueError, match="limits"):
        hi.HandleInterpolation(np.zeros((hi.MAX_KERNEL_ENTRIES // 100 + 1, 3)), np.arange(100))
