import numpy as np
import pytest

from addon.core.mesh_files import MeshFileError, read_off, write_obj
from tests import shapes


def test_off_round_trip_with_quads_and_comments(tmp_path):
    path = tmp_path / "quad.off"
    path.write_text("OFF\n# a comment\n4 1 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n")
    V, F = read_off(str(path))
    assert V.shape == (4, 3)
    assert F.tolist() == [[0, 1, 2], [0, 2, 3]]


def test_off_with_face_colours(tmp_path):
    path = tmp_path / "c.off"
    path.write_text("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2 255 0 0\n")
    assert read_off(str(path))[1].tolist() == [[0, 1, 2]]


@pytest.mark.parametrize("text, message", [
    ("PLY\n", "not an OFF file"),
    ("OFF\n10 1 0\n0 0 0\n", "header claims"),
    ("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n", "out of range"),
    ("OFF\n3 1 0\n0 0 x\n1 0 0\n0 1 0\n3 0 1 2\n", "bad vertex or face line"),
    ("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n5 0 1 2\n", "corners"),
])
def test_bad_off_files_name_the_problem(tmp_path, text, message):
    path = tmp_path / "bad.off"
    path.write_text(text)
    with pytest.raises(MeshFileError, match=message):
        read_off(str(path))


def test_shared_off_meshes_match_their_counts(data):
    V, F = read_off(data("meshes", "cow.off"))
    assert V.shape == (2762, 3) and F.shape == (5520, 3)


def test_write_obj_round_trips_float32(tmp_path):
    V, F = shapes.icosphere(1)
    V = V.astype(np.float32).astype(np.float64)
    path = tmp_path / "s.obj"
    write_obj(str(path), V, F)
    lines = path.read_text().splitlines()
    back = np.array([[float(x) for x in l.split()[1:]] for l in lines if l.startswith("v ")])
    assert np.array_equal(back.astype(np.float32), V.astype(np.float32))
    faces = np.array([[int(x) for x in l.split()[1:]] for l in lines if l.startswith("f ")]) - 1
    assert np.array_equal(faces, F)
