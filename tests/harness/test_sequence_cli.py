"""``sequence``, ``decode`` and ``export`` as a user runs them, on real frames, checked by
reading the outputs back with independent readers and Blender's own importers."""

import json
import shutil
import subprocess
import sys

import numpy as np
import pytest
from scipy.spatial import cKDTree

from addon.core.mesh_chunk import canonical_faces
from addon.core.sequence_codec import ERROR_BOUND
from headless.launch import in_blender_binary
from tests.conftest import REPO
from tests.harness.test_cli import harness
from tests.meshdata import read_obj_arrays

bpy = pytest.importorskip("bpy")
FRAMES = 8


@pytest.fixture(scope="module")
def cow_stream(tmp_path_factory):
    from tests.conftest import data_path

    root = tmp_path_factory.mktemp("cow")
    folder = root / "frames"
    folder.mkdir()
    for k in (1, 2, 3, 4, 5, 6, 7, 8, 10):  # 9 missing: numeric order, not a contiguous range
        shutil.copy(data_path("sequences", "elastic-cow", f"{k}.obj"), folder / f"{k}.obj")
    stream, report = root / "cow.owv", root / "cow.json"
    result = harness("sequence", str(folder), "-o", str(stream), "--psnr", "62", "--handles", "1",  # one step search
                     "--report", str(report))
    assert result.returncode == 0, result.stderr
    source = np.stack([read_obj_arrays(str(folder / f"{k}.obj"))[0] for k in (1, 2, 3, 4, 5, 6, 7, 8, 10)])
    return stream, json.loads(report.read_text()), source, root


def test_sequence_reaches_its_psnr_and_reports_every_byte(cow_stream):
    stream, report, source, _ = cow_stream
    assert report["layers_count"] == 9 and report["vertices"] == 2904
    assert report["psnr"] >= 62.0 and report["bytes"] == stream.stat().st_size
    assert report["bpvf"] == pytest.approx(8 * report["bytes"] / (9 * 2904))


def test_decode_writes_every_layer_in_input_order(cow_stream, tmp_path):
    stream, report, source, _ = cow_stream
    result = harness("decode", str(stream), "-o", str(tmp_path / "out"))
    assert result.returncode == 0, result.stderr
    frames = [read_obj_arrays(str(tmp_path / "out" / f"frame_{k:04d}.obj")) for k in range(9)]
    V = np.stack([v for v, _ in frames])
    assert np.abs(V - source).max() <= ERROR_BOUND * report["step"] + 1e-6
    first_faces = read_obj_arrays(str(cow_stream[3] / "frames" / "1.obj"))[1]
    assert all(np.array_equal(canonical_faces(f), canonical_faces(first_faces)) for _, f in frames)


@pytest.mark.skipif(in_blender_binary(), reason="a Blender binary's own Python has no numpy to run it with")
def test_decode_and_the_help_run_where_bpy_cannot_be_imported(cow_stream, tmp_path):
    without_bpy = "import runpy, sys; sys.modules['bpy'] = None; runpy.run_module('headless', run_name='__main__')"

    def run(*args):
        return subprocess.run([sys.executable, "-c", without_bpy, *args], cwd=REPO, capture_output=True, text=True,
                              timeout=300)

    assert run("--help").returncode == 0
    result = run("decode", str(cow_stream[0]), "-o", str(tmp_path / "plain"))
    assert result.returncode == 0, result.stderr
    assert harness("decode", str(cow_stream[0]), "-o", str(tmp_path / "harness")).returncode == 0
    names = sorted(p.name for p in (tmp_path / "harness").iterdir())
    assert len(names) == 9 and names == sorted(p.name for p in (tmp_path / "plain").iterdir())
    assert all((tmp_path / "plain" / n).read_bytes() == (tmp_path / "harness" / n).read_bytes() for n in names)
    needs_blender = run("info", "mesh.obj")  # the commands that need Blender say so, in one line
    assert needs_blender.returncode == 2 and needs_blender.stderr.count("\n") == 1
    assert needs_blender.stderr.startswith("octawave info: refused: this command needs Blender (import of bpy halted")


def test_decode_refuses_an_obj_name_for_a_sequence(cow_stream, tmp_path):
    result = harness("decode", str(cow_stream[0]), "-o", str(tmp_path / "x.obj"))
    assert result.returncode == 2 and "must name a folder" in result.stderr


def _frame_positions(obj, frame):
    from addon.blender import mesh_bridge

    bpy.context.scene.frame_set(frame)
    return mesh_bridge.mesh_arrays(obj, bpy.context.evaluated_depsgraph_get())[0]


def test_gltf_export_plays_back_every_layer(cow_stream, tmp_path):
    stream, report, source, _ = cow_stream
    glb = tmp_path / "cow.glb"
    result = harness("export", str(stream), "--gltf", str(glb))
    assert result.returncode == 0, result.stderr
    bpy.ops.wm.read_homefile(use_empty=True)
    bpy.ops.import_scene.gltf(filepath=str(glb))
    (obj,) = [o for o in bpy.context.scene.objects if o.type == "MESH"]
    assert len(obj.data.shape_keys.key_blocks) == 10  # basis + 9 morph targets
    start = int(bpy.context.scene.frame_start)
    d = np.linalg.norm(np.ptp(source[0], axis=0))
    for k in (0, 4, 8):  # glTF may reorder vertices: compare as point sets
        shown = _frame_positions(obj, start + k)
        gap = cKDTree(source[k]).query(shown)[0].max()
        assert gap <= ERROR_BOUND * report["step"] * np.sqrt(3) + 1e-4 * d, k


def test_alembic_export_plays_back_every_layer(cow_stream, tmp_path):
    stream, report, source, _ = cow_stream
    abc = tmp_path / "cow.abc"
    result = harness("export", str(stream), "--abc", str(abc))
    if not bpy.app.build_options.alembic:  # Debian's Blender package is built without it
        assert result.returncode == 2 and "built without Alembic support" in result.stderr
        return
    assert result.returncode == 0, result.stderr
    bpy.ops.wm.read_homefile(use_empty=True)
    bpy.ops.wm.alembic_import(filepath=str(abc))
    (obj,) = [o for o in bpy.context.scene.objects if o.type == "MESH"]
    for k in (0, 4, 8):
        shown = _frame_positions(obj, 1 + k)
        assert np.abs(shown - source[k]).max() <= ERROR_BOUND * report["step"] + 1e-4, k


def test_export_blend_and_bad_requests(cow_stream, tmp_path):
    stream = cow_stream[0]
    result = harness("export", str(stream), "--blend", str(tmp_path / "cow.blend"))
    assert result.returncode == 0 and (tmp_path / "cow.blend").stat().st_size > 0
    refused = harness("export", str(stream), "--gltf", str(tmp_path / "cow.fbx"))
    assert refused.returncode == 2 and "must end in .glb or .gltf" in refused.stderr
    refused = harness("sequence", str(tmp_path), "-o", str(tmp_path / "x.owv"))
    assert refused.returncode == 2 and "a sequence needs at least 2" in refused.stderr
    refused = harness("sequence", str(cow_stream[3] / "frames"), "-o", str(tmp_path / "x.owv"), "--psnr", "95")
    assert refused.returncode == 2 and "--psnr must be between 20 and 80" in refused.stderr
    refused = harness("sequence", str(cow_stream[3] / "frames"), "-o", str(tmp_path / "x.owv"), "--handles", "30")
    assert refused.returncode == 2 and "--handles must be between 0 and 25 %" in refused.stderr
    assert not (tmp_path / "x.owv").exists()


def test_frames_with_different_connectivity_are_refused(tmp_path, data):
    folder = tmp_path / "mixed"
    folder.mkdir()
    shutil.copy(data("sequences", "elastic-cow", "1.obj"), folder / "1.obj")
    shutil.copy(data("meshes", "bunny.obj"), folder / "2.obj")
    result = harness("sequence", str(folder), "-o", str(tmp_path / "x.owv"))
    assert result.returncode == 2 and "same connectivity in every frame" in result.stderr
    assert not (tmp_path / "x.owv").exists()

