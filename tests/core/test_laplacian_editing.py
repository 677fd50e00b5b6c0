"""Laplacian editing and handle deformation on a sphere and a bar: exact and symmetric cases."""

import numpy as np
import pytest

from addon.core.deform import HandleDeformer, grow_region
from addon.core.laplacian_editing import LaplacianEditor, cotangent_laplacian
from tests.shapes import icosphere


def rotation_z(angle):
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


@pytest.fixture(scope="module")
def sphere():
    V, F = icosphere(3)
    return V * np.array([1.0, 1.0, 2.0]), F


def test_cotangent_laplacian_of_a_sphere():
    V, F = icosphere(3)
    L, M = cotangent_laplacian(V, F)
    assert abs(L - L.T).max() < 1e-12 and np.allclose(L @ np.ones(len(V)), 0)
    assert M.sum() == pytest.approx(4 * np.pi, rel=0.02)
    # the Laplace–Beltrami of the position is −2 × the mean curvature normal: 2/r · n on a unit sphere
    mean_curvature_normal = (L @ V) / M[:, None]
    radial = np.einsum("ij,ij->i", mean_curvature_normal, V)
    assert np.median(radial) == pytest.approx(2.0, rel=0.01)
    assert np.abs(radial - 2.0).max() < 0.3  # the 12 valence-5 vertices are the worst (lumped areas)


def test_constraints_at_rest_give_the_rest_shape(sphere):
    V, F = sphere
    editor = LaplacianEditor(V, F, np.arange(0, len(V), 7))
    np.testing.assert_allclose(editor.solve(V[editor.constrained], iterations=2), V, atol=1e-9)


def test_a_rigid_motion_of_every_constraint_moves_the_mesh_rigidly(sphere):
    """With rotations re-estimated, a 90° turn keeps every detail; without them it shears."""
    V, F = sphere
    constrained = np.arange(0, len(V), 5)
    R = rotation_z(np.pi / 2)
    editor = LaplacianEditor(V, F, constrained)
    rotated = editor.solve(V[constrained] @ R.T + [0.3, 0, 0], iterations=15)
    assert np.abs(rotated - (V @ R.T + [0.3, 0, 0])).max() < 1e-3
    sheared = editor.solve(V[constrained] @ R.T + [0.3, 0, 0], iterations=0)
    assert np.abs(sheared - (V @ R.T + [0.3, 0, 0])).max() > 1e-3


def test_identity_rotations_give_the_biharmonic_interpolation(sphere):
    V, F = sphere
    editor = LaplacianEditor(V, F, np.arange(0, len(V), 9))
    shift = np.random.default_rng(0).normal(size=(len(editor.constrained), 3)) * 0.05
    solved = editor.solve(V[editor.constrained] + shift, iterations=0)
    np.testing.assert_allclose(solved - V, editor.interpolate(shift), atol=1e-10)


def test_bad_constraints_are_refused(sphere):
    V, F = sphere
    with pytest.raises(ValueError, match="at least one"):
        LaplacianEditor(V, F, [])
    with pytest.raises(ValueError, match="outside the mesh"):
        LaplacianEditor(V, F, [len(V)])
    with pytest.raises(ValueError, match="twice"):
        LaplacianEditor(V, F, [3, 3])


def test_a_rest_mesh_with_a_triangle_collapsed_to_a_point_is_refused(sphere):
    V, F = sphere
    V = V.copy()
    V[F[0]] = V[F[0, 0]]  # its neighbours keep one corner apart: zero area, unbounded cotangents
    with np.errstate(all="raise"), pytest.raises(ValueError, match="collapsed"):
        LaplacianEditor(V, F, [5])


def test_region_grows_by_edge_path_distance(sphere):
    V, F = sphere
    top = int(np.argmax(V[:, 2]))
    region = grow_region(V, F, [top], 1.0)
    assert top in region and 0 < len(region) < len(V)
    assert V[region, 2].min() > V[:, 2].max() - 1.0 - 1e-9  # a path is never shorter than the straight line


def test_handle_layers_move_from_rest_to_target_and_keep_the_fixed_region(sphere):
    V, F = sphere
    top = np.flatnonzero(V[:, 2] > 1.7)
    targets = V[top] + [0.4, 0.0, 0.2]
    deformer = HandleDeformer(V, F, top, targets, roi_radius=0.3, units=5)
    assert len(deformer.fixed) > 0
    start, _ = deformer.layer(0.0)
    np.testing.assert_allclose(start, V, atol=1e-9)
    end, report = deformer.layer(1.0)
    np.testing.assert_allclose(end[top], targets, atol=1e-9)
    np.testing.assert_array_equal(end[deformer.fixed], V[deformer.fixed])
    assert report["feature_alignment_error"] < 1e-8 and report["fixed_distortion"] == 0
    energies = deformer.start_energies  # the start kept is the one with the lower editing energy
    assert energies[deformer.start] == min(energies.values()) and report["start"] == deformer.start
    half, _ = deformer.layer(0.5)
    np.testing.assert_allclose(half[top], V[top] + 0.5 * (targets - V[top]), atol=1e-9)


def test_handle_deformer_refuses_bad_handles(sphere):
    V, F = sphere
    with pytest.raises(ValueError, match="no handle"):
        HandleDeformer(V, F, [], np.zeros((0, 3)))
    with pytest.raises(ValueError, match="one finite target per handle"):
        HandleDeformer(V, F, [1, 2], np.zeros((3, 3)))
    with pytest.raises(ValueError, match="distinct vertices"):
        HandleDeformer(V, F, [1, 1], np.zeros((2, 3)))


def test_morph_onto_a_remesh_of_a_stretched_sphere():
    """Source: an icosphere. Target: a 33² geometry-image remesh of the same sphere stretched
    along z (other connectivity). Features: vertices and their stretched positions."""
    from scipy.spatial import cKDTree

    from addon.core.geometry_image import bake_geometry_image
    from addon.core.morph import Morpher
    from addon.core.remesh import remesh

    V, F = icosphere(3)
    S = V / np.linalg.norm(V, axis=1, keepdims=True)
    stretched = V * [1.0, 1.0, 1.5]
    RV, RF = remesh(bake_geometry_image(stretched, F, S, 33).positions, 33)
    S_target = RV / np.linalg.norm(RV, axis=1)[:, None]  # a stretched sphere's radial map is bijective
    features = np.arange(0, len(V), 5)
    partners = cKDTree(RV).query(stretched[features])[1]  # up to 0.095 off: the remesh is coarse
    morpher = Morpher(V, F, S, RV, RF, S_target, features, partners, units=5)
    X, report = morpher.layer(1.0)
    np.testing.assert_allclose(X[features], RV[partners], atol=1e-9)
    assert report["feature_alignment_error"] < 1e-8

    def rms(Y):
        return np.sqrt(np.mean(np.sum((Y - stretched) ** 2, axis=1)))

    rotation_only = Morpher(V, F, S, RV, RF, S_target, features, partners, units=0).layer(1.0)[0]
    assert rms(X) < 0.05 and rms(X) < 0.5 * rms(rotation_only)  # the network learns the warp
    start, _ = morpher.layer(0.0)
    np.testing.assert_allclose(start, V)
    with pytest.raises(ValueError, match="at least 3 feature pairs"):
        Morpher(V, F, S, RV, RF, S_target, features[:2], partners[:2])


def test_a_morph_warp_that_would_fold_the_sphere_is_refused():
    """Features on one half of a sphere, with noise: the held-out choice alone keeps a network
    whose warp turns triangles of the empty half over; the morph's fold test keeps fewer units."""
    from addon.core.morph import _warped, folded_triangles
    from addon.core.wavelet_network import fit_network

    V, F = icosphere(3)
    S = V / np.linalg.norm(V, axis=1, keepdims=True)
    assert folded_triangles(S, F) == 0 and folded_triangles(S, F[:, ::-1]) == len(F)
    rng = np.random.default_rng(2)
    features = rng.choice(np.flatnonzero(S[:, 2] > 0.0), 40, replace=False)
    warp = 0.15 * np.column_stack([np.sin(3 * S[features, 0]), np.cos(3 * S[features, 1]), np.zeros(40)])
    warp += rng.normal(0, 0.05, warp.shape)
    free = fit_network(S[features], warp, units=15, holdout=0.25)
    kept = fit_network(S[features], warp, units=15, holdout=0.25,
                       admissible=lambda network: folded_triangles(_warped(S, network), F) == 0)
    assert folded_triangles(_warped(S, free), F) > 0
    assert folded_triangles(_warped(S, kept), F) == 0 and 0 < kept.report["units"] < free.report["units"]


def test_closest_rotations_match_the_svd_answer_on_every_kind_of_matrix():
    from addon.core.laplacian_editing import closest_rotations

    rng = np.random.default_rng(5)
    A = rng.normal(size=(300, 3, 3))  # about half turn orientation (det < 0)
    A[:50] = A[:50] @ np.diag([1.0, 1e-4, 1e-8])  # nearly singular
    A[50:100, :, 2] = 0.0  # rank 2: a flat one-ring
    A[100] = np.diag([2.0, 2.0, 2.0])  # a scaled rotation
    U, _, Vt = np.linalg.svd(A)
    U[np.linalg.det(U @ Vt) < 0, :, 2] *= -1
    R = closest_rotations(A)
    np.testing.assert_allclose(R, U @ Vt, atol=1e-9)
    np.testing.assert_allclose(R @ np.swapaxes(R, 1, 2), np.broadcast_to(np.eye(3), R.shape), atol=1e-12)
    assert np.linalg.det(R).min() > 0.999999
    np.testing.assert_allclose(R[100], np.eye(3), atol=1e-15)


def test_rotation_fit_recovers_a_rigid_rotation_at_every_vertex_and_sums_each_edge_at_both_ends(sphere):
    from addon.core.laplacian_editing import RotationFit

    V, F = sphere
    coo = cotangent_laplacian(V, F)[0].tocoo()
    upper = coo.row < coo.col
    edges, weights = np.stack([coo.row[upper], coo.col[upper]], axis=1), np.abs(coo.data[upper])
    fit = RotationFit(V, edges, weights)
    R = rotation_z(0.7) @ np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]])
    np.testing.assert_allclose(fit(V @ R.T + [3.0, -1.0, 2.0]), np.broadcast_to(R, (len(V), 3, 3)), atol=1e-12)
    # one vertex's fit is the Procrustes answer over exactly its own edges, from either end
    X = V + np.random.default_rng(3).normal(scale=0.05, size=V.shape)
    v = 17
    mine = (edges == v).any(axis=1)
    other = np.where(edges[mine, 0] == v, edges[mine, 1], edges[mine, 0])
    S = ((weights[mine, None, None] * (X[v] - X[other])[:, :, None]) * (V[v] - V[other])[:, None, :]).sum(axis=0)
    U, _, Vt = np.linalg.svd(S)
    np.testing.assert_allclose(fit(X)[v], U @ Vt, atol=1e-10)
