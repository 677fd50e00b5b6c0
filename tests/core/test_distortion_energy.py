import numpy as np
import pytest

from addon.core.distortion_energy import SymmetricDirichlet, svd2
from addon.core.trust_region import tangent_bases
from tests import shapes


def jittered_sphere(seed=0, scale=0.02):
    V, F = shapes.icosphere(1)
    S = V + np.random.default_rng(seed).normal(scale=scale, size=V.shape)
    return V, F, S / np.linalg.norm(S, axis=1, keepdims=True)


def test_svd2_reconstructs_signed():
    J = np.random.default_rng(1).normal(size=(50, 4))
    phi, sigma, psi = svd2(J)

    def rotation(t):
        return np.array([[np.cos(t), -np.sin(t)], [np.sin(t), np.cos(t)]])

    for k in range(50):
        rebuilt = rotation(phi[k]) @ np.diag(sigma[k]) @ rotation(psi[k]).T
        assert np.allclose(rebuilt, J[k].reshape(2, 2))
    assert np.all(np.sign(sigma[:, 1]) == np.sign(J[:, 0] * J[:, 3] - J[:, 1] * J[:, 2]))


@pytest.mark.parametrize("beta", [0.0, 8.0])
def test_gradient_matches_finite_differences(beta):
    V, F, S = jittered_sphere()
    energy = SymmetricDirichlet(V * [1.0, 1.3, 0.8], F, area_weight=beta)
    T = np.stack(tangent_bases(S), axis=2)
    value, gradient, hessians = energy.derivatives(S, T)
    assert value == pytest.approx(energy.value(S))
    h, numeric = 1e-6, np.zeros_like(S)
    for i in range(len(S)):
        for d in range(3):
            step = np.zeros_like(S)
            step[i, d] = h
            numeric[i, d] = (energy.value(S + step) - energy.value(S - step)) / (2 * h)
    assert np.allclose(gradient, numeric, atol=1e-6 * np.abs(gradient).max())
    assert np.linalg.eigvalsh(hessians).min() > -1e-9 * np.abs(hessians).max()


def test_unit_sphere_on_itself_is_near_the_minimum():
    V, F = shapes.icosphere(3)
    energy = SymmetricDirichlet(V, F, area_weight=8.0)
    # ψ = 4 at an isometry; flat triangles vs sphere area normalization leave a little
    assert energy.value(V) / (4 * np.pi) == pytest.approx(4.0, rel=0.02)


def test_flipped_triangle_has_infinite_energy():
    V, F, S = jittered_sphere()
    energy = SymmetricDirichlet(V, F)
    S = S.copy()
    S[0] = -S[0]
    assert energy.value(S) == np.inf
