"""``deform`` as a user runs it, on the cactus poses (the ground truth the benchmark uses)."""

import json

import numpy as np
import pytest

from tests.harness.test_cli import harness
from tests.meshdata import read_obj_arrays

pytest.importorskip("bpy")

def test_deform_harness_follows_a_cactus_pose(tmp_path, data):
    from addon.core.wavelet_network import farthest_points
    from tests.blender.readers import read_ply

    rest, faces = read_ply(data("sequences", "cactus", "cactus0.ply"))
    pose = read_ply(data("sequences", "cactus", "cactus5.ply"))[0]
    handles = farthest_points(rest, 105)
    (tmp_path / "h.txt").write_text(" ".join(map(str, handles)))
    result = harness("deform", data("sequences", "cactus", "cactus0.ply"), "--target",
                     data("sequences", "cactus", "cactus5.ply"), "--handles", str(tmp_path / "h.txt"),
                     "--roi-radius", "1", "--layers", "2", "-o", str(tmp_path / "out"), "--report", str(tmp_path / "r.json"))
    assert result.returncode == 0, result.stderr
    last = read_obj_arrays(str(tmp_path / "out" / "deform_0002.obj"))[0]
    d = np.linalg.norm(np.ptp(rest, axis=0))
    assert np.sqrt(np.mean(np.sum((last - pose) ** 2, axis=1))) / d < 0.001  # Blender's modifier: 0.097 %
    report = json.loads((tmp_path / "r.json").read_text())
    assert len(report["layers"]) == 2 and report["handles"] == 105


def test_deform_harness_refuses_bad_handle_files(tmp_path, data):
    (tmp_path / "h.txt").write_text("1 2 x")
    mesh = data("sequences", "cactus", "cactus0.ply")
    result = harness("deform", mesh, "--target", mesh, "--handles", str(tmp_path / "h.txt"), "-o", str(tmp_path / "o"))
    assert result.returncode == 2 and "whole numbers" in result.stderr
    (tmp_path / "h.txt").write_text("1 99999")
    result = harness("deform", mesh, "--target", mesh, "--handles", str(tmp_path / "h.txt"), "-o", str(tmp_path / "o"))
    assert result.returncode == 2 and "must lie in 0..5260" in result.stderr
    (tmp_path / "h.txt").write_text("1 2")
    result = harness("deform", mesh, "--target", data("meshes", "bunny.obj"), "--handles", str(tmp_path / "h.txt"),
                     "-o", str(tmp_path / "o"))
    assert result.returncode == 2 and "same vertices" in result.stderr
    result = harness("deform", mesh, "--target", mesh, "--handles", str(tmp_path / "h.txt"), "--wavelets", "101",
                     "-o", str(tmp_path / "o"))
    assert result.returncode == 2 and "--wavelets 0 to 100" in result.stderr  # what a stream may ask a decoder to train


def test_deform_harness_morphs_onto_other_connectivity(tmp_path, data):
    """Mode 2: cactus pose 0 onto a 65² remesh of pose 5 (other connectivity)."""
    from scipy.spatial import cKDTree

    from addon.core.geometry_image import bake_geometry_image
    from addon.core.mesh_files import write_obj
    from addon.core.parameterize import parameterize
    from addon.core.remesh import remesh
    from addon.core.wavelet_network import farthest_points
    from tests.blender.readers import read_ply

    rest, faces = read_ply(data("sequences", "cactus", "cactus0.ply"))
    pose = read_ply(data("sequences", "cactus", "cactus5.ply"))[0]
    RV, RF = remesh(bake_geometry_image(pose, faces, parameterize(pose, faces)[0], 65).positions, 65)
    write_obj(str(tmp_path / "remesh.obj"), RV, RF)
    features = farthest_points(rest, 105)
    (tmp_path / "f.txt").write_text(" ".join(map(str, features)))
    (tmp_path / "t.txt").write_text(" ".join(map(str, cKDTree(RV).query(pose[features])[1])))
    result = harness("deform", data("sequences", "cactus", "cactus0.ply"), "--target", str(tmp_path / "remesh.obj"),
                     "--handles", str(tmp_path / "f.txt"), "--target-handles", str(tmp_path / "t.txt"),
                     "--layers", "1", "-o", str(tmp_path / "out"))
    assert result.returncode == 0, result.stderr
    X = read_obj_arrays(str(tmp_path / "out" / "deform_0001.obj"))[0]
    d = np.linalg.norm(np.ptp(rest, axis=0))
    # The feature targets are the remesh vertices nearest the pose's features (0.5 % of d off, on a
    # remesh with edges of 1.7 % of d), so rounding-level changes to either sphere map move this
    # error within 1.0–2.1 %. Debian's numpy 2.2 gave other (as good) sphere maps, on which the
    # network kept 13 units whose warp folded 210 triangles: 4.1 % until the morph refused folds.
    assert np.sqrt(np.mean(np.sum((X - pose) ** 2, axis=1))) / d < 0.03
    (tmp_path / "t.txt").write_text("1 2 3")
    result = harness("deform", data("sequences", "cactus", "cactus0.ply"), "--target", str(tmp_path / "remesh.obj"),
                     "--handles", str(tmp_path / "f.txt"), "--target-handles", str(tmp_path / "t.txt"),
                     "-o", str(tmp_path / "out"))
    assert result.returncode == 2 and "feature pairs need the same count" in result.stderr


def test_deform_target_goes_through_the_same_checks_as_any_mesh(tmp_path, data):
    (tmp_path / "h.txt").write_text("1 2")
    (tmp_path / "target.txt").write_text("not a mesh")
    mesh = data("sequences", "cactus", "cactus0.ply")
    result = harness("deform", mesh, "--target", str(tmp_path / "target.txt"), "--handles", str(tmp_path / "h.txt"),
                     "-o", str(tmp_path / "o"))
    assert result.returncode == 2 and "unsupported file type '.txt'" in result.stderr
