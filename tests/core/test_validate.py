import numpy as np
import pytest

from addon.core.validate import MeshRefused, require_surface, validate_mesh
from tests import shapes


@pytest.mark.parametrize("make", [shapes.tetrahedron, shapes.octahedron, lambda: shapes.icosphere(3)])
def test_closed_genus0_meshes_are_accepted(make):
    report = validate_mesh(*make())
    assert report.accepted and report.reason is None
    assert report.euler_characteristic == 2 and report.genus == 0


def test_torus_is_refused_with_its_genus():
    report = validate_mesh(*shapes.torus())
    assert not report.accepted
    assert report.genus == 1 and report.euler_characteristic == 0
    assert "genus 1" in report.reason


def test_open_mesh_is_closable_and_named():
    V, F = shapes.remove_faces(*shapes.icosphere(1), [3])
    report = validate_mesh(V, F)
    assert not report.accepted and report.closable
    assert report.boundary_loops == 1 and report.boundary_edges == 3
    assert "1 boundary loop" in report.reason and "Close Holes" in report.reason


def test_open_torus_is_not_closable():
    V, F = shapes.remove_faces(*shapes.torus(), [0])
    report = validate_mesh(V, F)
    assert not report.closable and report.genus == 1
    assert "Close Holes" not in report.reason


def test_components_nonfinite_and_tiny_meshes():
    two = validate_mesh(*shapes.disjoint_union(shapes.tetrahedron(), shapes.octahedron()))
    assert two.components == 2 and "2 separate components" in two.reason
    V, F = shapes.octahedron()
    V = V.copy()
    V[2] = np.nan
    assert validate_mesh(V, F).non_finite_vertices == 1
    tiny = validate_mesh(np.zeros((3, 3)), np.array([[0, 1, 2]]))
    assert "only 3 vertices" in tiny.reason


def test_non_manifold_edge_zero_area_and_duplicates():
    V, F = shapes.octahedron()
    # a fin: a third face on edge (0, 2)
    fin_V = np.vstack([V, [[0.5, 0.5, 2.0]]])
    fin = validate_mesh(fin_V, np.vstack([F, [[0, 2, 6]]]))
    assert fin.non_manifold_edges == 1 and "1 non-manifold edge" in fin.reason
    flat = V.copy()
    flat[4] = [0.5, 0.5, 0.0]  # apex pushed into the plane of 0 and 2: faces (0,2,4) collapse
    assert validate_mesh(flat, F).zero_area_faces >= 1
    dup = validate_mesh(V, np.vstack([F, F[:1]]))
    assert dup.duplicate_faces == 1


def test_loose_vertex_is_refused():
    V, F = shapes.octahedron()
    report = validate_mesh(np.vstack([V, [[3.0, 3.0, 3.0]]]), F)
    assert report.unreferenced_vertices == 1 and "1 loose vertex" in report.reason


def test_require_surface_closes_only_when_asked():
    V, F = shapes.remove_faces(*shapes.icosphere(1), [3, 20])
    with pytest.raises(MeshRefused, match="boundary loop"):
        require_surface(V, F)
    V2, F2, report = require_surface(V, F, close_holes=True)
    assert report.boundary_loops == 2
    assert len(V2) == len(V) + 2 and np.array_equal(V2[:len(V)], V)
    assert validate_mesh(V2, F2).accepted


def test_invariant_under_rotation_and_scale():
    V, F = shapes.icosphere(2)
    Q, _ = np.linalg.qr(np.random.default_rng(0).normal(size=(3, 3)))
    a, b = validate_mesh(V, F).to_dict(), validate_mesh(1e-3 * V @ Q.T + 7, F).to_dict()
    assert a == b
