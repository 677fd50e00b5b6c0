import bpy
import numpy as np
import pytest

from addon.blender import mesh_bridge
from addon.core.bake import bake_matrix
from addon.operators.parameterize import SPHERE_ATTRIBUTE
from addon.ui.properties import stored_report
from tests import shapes
from tests.blender.helpers import fingerprint, mesh_object


def parameterized_ellipsoid():
    V, F = shapes.icosphere(3)
    obj = mesh_object(V * [2.0, 1.0, 0.5], F)
    bpy.ops.octawave.parameterize(add_shape_key=False)
    return obj


def test_poll_asks_for_a_sphere_map_first(scene):
    mesh_object(*shapes.icosphere(1))
    with pytest.raises(RuntimeError, match="Parameterize the mesh first"):
        bpy.ops.octawave.bake_geometry_image()


def test_bake_writes_raw_positions_into_a_packed_data_image(scene):
    obj = parameterized_ellipsoid()
    assert bpy.ops.octawave.bake_geometry_image(size="65") == {"FINISHED"}
    image = bpy.data.images[f"OW GIM {obj.name}"]
    assert tuple(image.size) == (65, 65) and image.is_float and image.packed_file is not None
    assert image.colorspace_settings.name == "Non-Color"
    V, F = mesh_bridge.mesh_arrays(obj)
    S = mesh_bridge.read_point_vectors(obj.data, SPHERE_ATTRIBUTE)
    expected = bake_matrix(S / np.linalg.norm(S, axis=1, keepdims=True), F, 65) @ V
    pixels = mesh_bridge.read_image_pixels(image)
    assert np.allclose(pixels[:, :3], expected, atol=1e-5) and np.all(pixels[:, 3] == 1)
    assert np.allclose(image["octawave_bbox_min"], V.min(axis=0))
    preview = mesh_bridge.read_image_pixels(bpy.data.images[f"OW GIM {obj.name} Preview"])
    assert preview[:, :3].min() >= -1e-6 and preview[:, :3].max() <= 1 + 1e-6
    assert stored_report(obj, "geometry_image")["psnr"] > 45


def test_geometry_image_survives_save_and_reload(scene, tmp_path):
    name = parameterized_ellipsoid().name
    bpy.ops.octawave.bake_geometry_image(size="65")
    before = mesh_bridge.read_image_pixels(bpy.data.images[f"OW GIM {name}"])
    path = str(tmp_path / "gim.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    bpy.ops.wm.open_mainfile(filepath=path)
    image = bpy.data.images[f"OW GIM {name}"]
    assert np.array_equal(mesh_bridge.read_image_pixels(image), before)
    assert image["octawave_object"] == name and len(image["octawave_bbox_max"]) == 3


def test_exr_file_holds_the_same_pixels(scene, tmp_path):
    obj = parameterized_ellipsoid()
    path = str(tmp_path / "gim.exr")
    bpy.ops.octawave.bake_geometry_image(size="65", filepath=path)
    raw = mesh_bridge.read_image_pixels(bpy.data.images[f"OW GIM {obj.name}"])
    loaded = bpy.data.images.load(path)
    loaded.colorspace_settings.name = "Non-Color"
    assert np.array_equal(mesh_bridge.read_image_pixels(loaded), raw)


def test_refusals_change_nothing(scene, tmp_path):
    obj = parameterized_ellipsoid()
    before = fingerprint()
    with pytest.raises(RuntimeError, match="must be an .exr"):
        bpy.ops.octawave.bake_geometry_image(filepath=str(tmp_path / "x.png"))
    S = mesh_bridge.read_point_vectors(obj.data, SPHERE_ATTRIBUTE)
    S[:, 2] *= -1  # a mirrored map is flipped everywhere
    mesh_bridge.write_point_vectors(obj.data, SPHERE_ATTRIBUTE, S)
    before = fingerprint()
    with pytest.raises(RuntimeError, match="flipped triangles"):
        bpy.ops.octawave.bake_geometry_image()
    assert fingerprint() == before


def test_remesh_object_and_normal_image(scene):
    from addon.core.validate import validate_mesh

    obj = parameterized_ellipsoid()
    bpy.ops.octawave.bake_geometry_image(size="65", add_remesh=True, add_normals=True)
    remeshed = bpy.data.objects[f"{obj.name} GIM remesh"]
    V, F = mesh_bridge.mesh_arrays(remeshed)
    assert len(V) == 65 * 65 - 2 * 65 + 3 and validate_mesh(V, F).accepted
    normals = mesh_bridge.read_image_pixels(bpy.data.images[f"OW GIM {obj.name} Normals"])[:, :3] * 2 - 1
    assert np.allclose(np.linalg.norm(normals, axis=1), 1.0, atol=1e-4)
    # re-running replaces its own remesh instead of adding another
    bpy.ops.octawave.bake_geometry_image(size="65", add_remesh=True)
    assert sum(o.name.startswith(f"{obj.name} GIM remesh") for o in bpy.data.objects) == 1


def test_an_object_the_user_named_like_a_remesh_is_not_replaced(scene):
    obj = parameterized_ellipsoid()
    theirs = mesh_object(*shapes.octahedron(), name=f"{obj.name} GIM remesh")
    bpy.ops.object.select_all(action="DESELECT")
    obj.select_set(True)
    bpy.context.view_layer.objects.active = obj
    bpy.ops.octawave.bake_geometry_image(size="65", add_remesh=True)
    assert len(theirs.data.vertices) == 6
