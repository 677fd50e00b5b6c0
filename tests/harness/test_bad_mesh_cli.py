"""Every harness command that takes a mesh refuses a bad one: exit 2, one line naming the defect,
and no output written."""

import shutil

import pytest

from addon.core.mesh_files import write_obj
from tests import shapes
from tests.harness.test_cli import harness


def commands(mesh, out):
    """Each mesh-taking command with ``mesh`` as its input and its outputs under ``out``."""
    frames = out / "frames"
    frames.mkdir()
    for k in (1, 2):
        shutil.copy(mesh, frames / f"{k}{mesh.suffix}")
    handles = out.parent / "handles.txt"
    handles.write_text("0\n1\n")
    return {
        "parameterize": ["parameterize", str(mesh), "--out", str(out / "sphere.obj")],
        "bake": ["bake", str(mesh), "--out", str(out / "gim.exr")],
        "compress": ["compress", str(mesh), "-o", str(out / "mesh.owv")],
        "sequence": ["sequence", str(frames), "-o", str(out / "seq.owv")],
        "deform": ["deform", str(mesh), "--target", str(mesh), "--handles", str(handles), "-o", str(out / "frames_out")],
    }


@pytest.fixture(params=["genus 2", "non-manifold vertex"])
def bad_mesh(request, tmp_path, data):
    if request.param == "genus 2":
        path = tmp_path / "slab.obj"
        write_obj(str(path), *shapes.holed_slab(2))
    else:
        path = tmp_path / "cow.obj"
        shutil.copy(data("meshes", "bad_input", "cow.obj"), path)
    return path, request.param


@pytest.mark.parametrize("command", ["parameterize", "bake", "compress", "sequence", "deform"])
def test_every_mesh_command_refuses_a_bad_mesh_in_one_line(bad_mesh, tmp_path, command):
    mesh, defect = bad_mesh
    out = tmp_path / "out"
    out.mkdir()
    args = commands(mesh, out)[command]
    before = sorted(p.name for p in out.rglob("*"))
    result = harness(*args)
    assert result.returncode == 2, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"octawave {command}: refused:") and defect in lines[0], lines
    assert sorted(p.name for p in out.rglob("*")) == before


def test_holed_slab_is_the_genus_it_claims():
    from addon.core.validate import validate_mesh

    for holes in range(4):
        report = validate_mesh(*shapes.holed_slab(holes))
        assert (report.genus, report.euler_characteristic, report.components) == (holes, 2 - 2 * holes, 1)
        assert report.non_manifold_vertices == report.non_manifold_edges == report.inconsistent_edges == 0
