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
    phi, s1, s2, psi = svd2(*J.T)
    sigma = np.stack([s1, s2], axis=1)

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
    assert np.linalg.eigvalsh(hessians.transpose(2, 0, 1)).min() > -1e-9 * np.abs(hessians).max()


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
    # A zero-length edge gives NaN frames; that is refused too, not returned as a NaN energy.
    triangle = SymmetricDirichlet(np.eye(3), np.array([[0, 1, 2]]))
    with np.errstate(invalid="ignore", divide="ignore"):
        assert triangle.value(np.array([[1.0, 0, 0], [1.0, 0, 0], [0, 1.0, 0]])) == np.inf


@pytest.mark.parametrize("beta", [0.0, 8.0])
def test_hessians_are_the_projected_second_derivative_through_the_frame_jacobian(beta):
    """Each triangle's Hessian is ``area · Kᵀ ⌊d²ψ/dJ²⌋₊ K``: K the derivative of J in the corners'
    tangent coordinates with the frame held fixed, ⌊·⌋₊ the 4 × 4 Hessian of ψ(J) (here by
    finite differences, independent of the analytic eigensystem) with negative eigenvalues
    clamped."""
    V, F, S = jittered_sphere(seed=2, scale=0.05)
    energy = SymmetricDirichlet(V * [1.0, 1.3, 0.8], F, area_weight=beta)
    T = np.stack(tangent_bases(S), axis=2)
    hessians = energy.derivatives(S, T)[2].transpose(2, 0, 1)
    J, x, y, _ = energy._jacobians(np.ascontiguousarray(S.T), slice(None))
    J = np.stack(J, axis=1)  # (m, 4) row-major

    def psi_of(J):
        s1, s2 = svd2(*J.T)[1:3]
        return s1 ** 2 + s2 ** 2 + s1 ** -2 + s2 ** -2 + beta * (s1 * s2 + 1 / (s1 * s2) - 2)

    h, eye = 1e-4, np.eye(4)
    d2psi = np.empty((len(F), 4, 4))
    for i in range(4):
        for j in range(4):
            d2psi[:, i, j] = (psi_of(J + h * (eye[i] + eye[j])) - psi_of(J + h * (eye[i] - eye[j]))
                              - psi_of(J - h * (eye[i] - eye[j])) + psi_of(J - h * (eye[i] + eye[j]))) / (4 * h * h)
    lam, Q = np.linalg.eigh(d2psi)
    projected = Q @ (np.maximum(lam, 0)[:, :, None] * Q.transpose(0, 2, 1))
    frames = np.stack([x.T, y.T], axis=1)  # (m, 2, 3)
    R = frames[:, None] @ T[F]  # (m, corner, 2 frame axes, 2 tangent axes)
    G = energy._G.transpose(2, 0, 1)  # (m, corner, 2)
    K = np.einsum("tcip,tcj->tijcp", R, G).reshape(len(F), 4, 6)
    expected = energy.area[:, None, None] * (K.transpose(0, 2, 1) @ projected @ K)
    assert np.abs(hessians - expected).max() < 1e-5 * np.abs(expected).max()


def test_triangle_values_sum_to_the_energy_and_a_restricted_energy_keeps_its_triangles_values():
    V, F, S = jittered_sphere(seed=2, scale=0.05)
    energy = SymmetricDirichlet(V * np.array([1.5, 1.0, 0.7]), F, area_weight=8.0)
    values = energy.triangle_values(S)
    assert np.isclose(values.sum(), energy.value(S), rtol=1e-12)
    faces = np.array([0, 3, 7, 11])
    vertices = np.unique(F[faces])[::-1]  # any order: the restricted energy renumbers
    sub = energy.restricted(faces, vertices)
    assert sub.n == len(vertices)
    np.testing.assert_allclose(sub.triangle_values(S[vertices]), values[faces], rtol=1e-12)
    np.testing.assert_array_equal(vertices[sub.F], F[faces])
