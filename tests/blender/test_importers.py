"""The harness's importer settings keep each file's coordinates and vertex order exactly."""

import numpy as np
import pytest

from addon.blender import mesh_bridge
from addon.core.mesh_files import read_off
from headless import scene as harness_scene
from headless.errors import Refused
from tests import shapes
from tests.blender import readers


@pytest.mark.parametrize("parts, reader", [
    (("meshes", "bunny.obj"), readers.read_obj),
    (("meshes", "bad_input", "beetle.obj"), readers.read_obj),
    (("meshes", "horse.ply"), readers.read_ply),
    (("sequences", "cactus", "cactus3.ply"), readers.read_ply),
    (("meshes", "fandisk.off"), read_off),
])
def test_import_keeps_coordinates_and_order(scene, data, parts, reader):
    path = data(*parts)
    V_file, F_file = reader(path)
    (obj,) = harness_scene.load_meshes(path)
    V, F = mesh_bridge.mesh_arrays(obj)
    assert np.array_equal(V.astype(np.float32), V_file.astype(np.float32))
    assert np.array_equal(np.sort(F, axis=1), np.sort(F_file, axis=1)) or np.array_equal(F, F_file)


def test_stl_import_welds_corners_in_first_seen_order(scene, tmp_path):
    V, F = shapes.icosphere(1)
    path = tmp_path / "s.stl"
    readers.write_binary_stl(str(path), V, F)
    (obj,) = harness_scene.load_meshes(str(path))
    V2, F2 = mesh_bridge.mesh_arrays(obj)
    first_seen = np.unique(F.ravel(), return_index=True)[1]
    order = F.ravel()[np.sort(first_seen)]
    assert len(V2) == len(V)
    assert np.allclose(V2, V[order], atol=1e-6)


def test_obj_with_loose_vertex_is_refused_not_renumbered(scene, tmp_path):
    V, F = shapes.octahedron()
    path = tmp_path / "loose.obj"
    lines = [f"v {x} {y} {z}" for x, y, z in np.vstack([V, [[5, 5, 5]]])]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in F]
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(Refused, match="1 loose vertices"):
        harness_scene.load_meshes(str(path))


@pytest.mark.parametrize("name, content, message", [
    ("missing.obj", None, "no such file"),
    ("mesh.xyz", "1 2 3", "unsupported file type"),
    ("empty.obj", "# nothing\n", "holds no mesh"),
    ("broken.off", "OFF\n9 9 0\n", "header claims"),
])
def test_unreadable_inputs_are_refused(scene, tmp_path, name, content, message):
    path = tmp_path / name
    if content is not None:
        path.write_text(content)
    with pytest.raises(Refused, match=message):
        harness_scene.load_meshes(str(path))
