import numpy as np
import pytest

from addon.core.bake import bake_matrix, readback_matrix
from addon.core.metrics import vertex_errors
from addon.core.parameterize import parameterize
from addon.core.validate import MeshRefused
from tests import shapes
from tests.conftest import data_path
from tests.meshdata import load


def random_rotation(seed):
    Q, R = np.linalg.qr(np.random.default_rng(seed).normal(size=(3, 3)))
    return Q * np.sign(np.diag(R))


def test_sphere_maps_to_a_rotation_of_itself():
    V, F = shapes.icosphere(3)
    S, report = parameterize(V, F)
    assert report["flips"] == 0
    # distances between sphere points are those of the mesh: the map is a rigid motion
    i, j = np.random.default_rng(0).integers(0, len(V), size=(2, 2000))
    assert np.allclose(np.linalg.norm(S[i] - S[j], axis=1), np.linalg.norm(V[i] - V[j], axis=1), atol=0.02)
    assert report["angle_distortion_mean_deg"] < 1.0
    assert report["area_ratio_p1"] > 0.95 and report["area_ratio_p99"] < 1.05


def test_rotated_scaled_input_gives_the_same_quality():
    V, F = shapes.icosphere(2)
    V = V * np.array([1.5, 1.0, 0.7])
    _, a = parameterize(V, F)
    _, b = parameterize(1e-3 * V @ random_rotation(3).T + 5.0, F)
    for key in ("within_4x", "area_ratio_p50", "angle_distortion_mean_deg"):
        assert b[key] == pytest.approx(a[key], rel=0.02, abs=1e-3), key


def test_inward_faces_are_handled():
    V, F = shapes.icosphere(2)
    S, report = parameterize(V * [1.2, 1, 1], F[:, ::-1])
    assert report["inward_faces"] and report["flips"] == 0


def test_conformal_baseline_is_bijective_but_worse():
    V, F = shapes.icosphere(2)
    V = V * np.array([3.0, 1.0, 1.0])
    _, trsp = parameterize(V, F)
    _, conformal = parameterize(V, F, method="conformal")
    assert conformal["flips"] == 0
    assert trsp["within_4x"] >= conformal["within_4x"]


def test_unknown_method():
    with pytest.raises(ValueError, match="unknown parameterization method"):
        parameterize(*shapes.octahedron(), method="magic")


@pytest.mark.parametrize("mesh, reason", [
    (shapes.torus(), "genus 1"),
    (shapes.disjoint_union(shapes.icosphere(1), shapes.octahedron()), "2 separate components"),
    (shapes.remove_faces(*shapes.icosphere(1), [0]), "1 boundary loop"),
])
def test_a_mesh_that_is_not_a_closed_genus_0_surface_is_refused_with_the_validation_reason(mesh, reason):
    # Called on the 41-piece chicken-crossing, the start used to fail with an IndexError.
    with pytest.raises(MeshRefused, match=reason):
        parameterize(*mesh)


def test_a_surface_the_caller_validated_is_not_validated_again(monkeypatch):
    from addon.core import parameterize as module

    calls, validate = [], module.validate_mesh
    monkeypatch.setattr(module, "validate_mesh", lambda V, F: calls.append(len(V)) or validate(V, F))
    V, F = shapes.icosphere(1)
    plain, _ = parameterize(V, F)
    assert calls == [len(V)]
    trusted, _ = parameterize(V, F, validated=True)
    assert calls == [len(V)] and np.array_equal(trusted, plain)


SHARED = ["sphere.obj", "spot_low_resolution.obj", "decimated-knight.off", "cow.off", "bunny.obj",
          "decimated-max.obj", "fandisk.off", "armadillo.obj"]


@pytest.mark.parametrize("name", SHARED)
def test_shared_meshes_map_bijectively_with_a_good_round_trip(name):
    V, F = load(data_path("meshes", name))
    S, report = parameterize(V, F)
    assert report["flips"] == 0
    assert abs(report["total_area"] - 4 * np.pi) < 1e-6
    assert report["within_4x"] >= 0.99
    psnr = vertex_errors(V, readback_matrix(S, 257) @ (bake_matrix(S, F, 257) @ V))["psnr"]
    assert psnr >= 50


def test_horse_extremities_get_a_bijective_start_and_a_45_db_round_trip():
    # A single pinned face crowds the horse's legs below float precision; the extremity
    # loop pin must take over. 40 iterations keep the test short (the default runs to 100).
    V, F = load(data_path("meshes", "horse.ply"))
    S, report = parameterize(V, F, max_iterations=40)
    assert report["init_pin"] == "extremity loop"
    assert report["flips"] == 0 and abs(report["total_area"] - 4 * np.pi) < 1e-6
    psnr = vertex_errors(V, readback_matrix(S, 257) @ (bake_matrix(S, F, 257) @ V))["psnr"]
    assert psnr >= 45
