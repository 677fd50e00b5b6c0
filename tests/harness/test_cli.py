"""The harness as a user runs it: ``python -m headless …`` in a subprocess."""

import json
import os
import subprocess
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

from tests.conftest import GOOD_MESHES, REPO

pytest.importorskip("bpy")


def harness(*args, timeout=600, env=None):
    """The harness in a new process: ``python -m headless`` (bpy module) or ``blender -b … run.py``."""
    from headless.launch import harness_command

    return subprocess.run([*harness_command(), *args], cwd=REPO, capture_output=True, text=True, timeout=timeout,
                          env=None if env is None else {**os.environ, **env})


def test_help_on_every_command():
    top = harness("--help")
    assert top.returncode == 0 and "info" in top.stdout and "demo" in top.stdout
    commands = ("info", "parameterize", "bake", "compress", "decode", "deform", "sequence", "export", "batch", "demo",
                "render-figures")
    with ThreadPoolExecutor(max_workers=4) as pool:  # each process mostly starts Blender: a few at a time
        results = list(pool.map(lambda command: harness(command, "--help"), commands))
    for command, result in zip(commands, results):
        assert result.returncode == 0 and "--report" in result.stdout, command


def test_a_bad_thread_count_is_refused_in_one_line(data, tmp_path):
    out = tmp_path / "sphere.obj"
    result = harness("parameterize", data("meshes", "bunny.obj"), "--out", str(out), env={"OCTAWAVE_THREADS": "two"})
    assert result.returncode == 2 and not out.exists()
    assert result.stderr.strip() == ("octawave parameterize: refused: OCTAWAVE_THREADS must be a positive integer, "
                                     "not 'two'")


@pytest.mark.parametrize("name", GOOD_MESHES)
def test_info_accepts_every_good_mesh(data, tmp_path, name):
    report_path = tmp_path / "r.json"
    result = harness("info", data("meshes", name), "--report", str(report_path))
    assert result.returncode == 0, result.stderr
    (obj,) = json.loads(report_path.read_text())["objects"]
    assert obj["verdict"] == "accepted" and obj["genus"] == 0 and obj["euler_characteristic"] == 2


EXPECTED_COUNTS = {  # the data README's table
    "armadillo.obj": (14587, 29170), "bunny.obj": (3301, 6598), "horse.ply": (48485, 96966),
    "3holes.off": (3596, 7200), "beetle.obj": (1148, 2053), "torus.obj": (2304, 4608),
}


@pytest.mark.parametrize("name, defect, chi", [
    ("torus.obj", "genus 1", 0),
    ("3holes.off", "genus 3", -4),
    ("cow.obj", "1 non-manifold vertex", 1),
    ("beetle.obj", "47 non-manifold edges", -3),
    ("cube_no_bottom.obj", "1 boundary loop (8 boundary edges)", 1),
])
def test_info_refuses_bad_meshes_with_the_defect(data, tmp_path, name, defect, chi):
    report_path = tmp_path / "r.json"
    result = harness("info", data("meshes", "bad_input", name), "--report", str(report_path))
    assert result.returncode == 2
    reason = result.stderr.strip().splitlines()[-1]
    assert reason.startswith("octawave info: refused:") and defect in reason
    (obj,) = json.loads(report_path.read_text())["objects"]
    assert obj["euler_characteristic"] == chi
    if name == "beetle.obj":
        assert obj["components"] == 2 and obj["boundary_loops"] == 23 and obj["boundary_edges"] == 296


def test_counts_match_the_data_readme(data, tmp_path):
    for name, (v, f) in EXPECTED_COUNTS.items():
        folder = ("meshes",) if name in GOOD_MESHES else ("meshes", "bad_input")
        report_path = tmp_path / f"{name}.json"
        harness("info", data(*folder, name), "--report", str(report_path))
        (obj,) = json.loads(report_path.read_text())["objects"]
        assert (obj["vertices"], obj["faces"]) == (v, f), name


def test_close_holes_accepts_the_open_cube(data):
    result = harness("info", "--close-holes", data("meshes", "bad_input", "cube_no_bottom.obj"))
    assert result.returncode == 0 and "accepted after closing holes" in result.stdout


def test_missing_file_is_one_line_exit_2(tmp_path):
    result = harness("info", str(tmp_path / "nope.obj"))
    assert result.returncode == 2
    assert result.stderr.strip().splitlines() == [f"octawave info: refused: no such file: {tmp_path / 'nope.obj'}"]


def test_demo_writes_its_report(tmp_path):
    result = harness("demo", "--out", str(tmp_path))
    assert result.returncode == 0, result.stderr
    report = json.loads((tmp_path / "report.json").read_text())
    assert report["validation"]["verdict"] == "accepted"
    assert report["parameterization"]["flips"] == 0 and (tmp_path / "spot_sphere.obj").exists()
    assert report["geometry_image"]["psnr"] > 55 and (tmp_path / "spot_gim.exr").exists()
    assert [layer["keep"] for layer in report["compression"]["layers"]] == [2, 5, 10, 20]
    assert (tmp_path / "spot.owv").stat().st_size == report["compression"]["stream_bytes"]
    assert (tmp_path / "spot.blend").exists() and (tmp_path / "spot_remesh.obj").exists()


def test_parameterize_writes_an_independently_checkable_sphere(data, tmp_path):
    from tests.meshdata import load

    out, report_path = tmp_path / "sphere.obj", tmp_path / "r.json"
    result = harness("parameterize", data("meshes", "spot_low_resolution.obj"), "-o", str(out),
                     "--report", str(report_path))
    assert result.returncode == 0, result.stderr
    V, F = load(data("meshes", "spot_low_resolution.obj"))
    S, F_out = load(str(out))
    assert S.shape == V.shape and np.array_equal(F_out, F)
    assert np.allclose(np.linalg.norm(S, axis=1), 1.0, atol=1e-6)
    a, b, c = S[F[:, 0]], S[F[:, 1]], S[F[:, 2]]
    assert (np.einsum("ij,ij->i", a, np.cross(b, c)) > 0).all()
    assert json.loads(report_path.read_text())["parameterization"]["flips"] == 0


@pytest.mark.parametrize("args, message", [
    (["--out", "x.ply"], "must name an .obj"),
    (["--out", "x.obj", "--iterations", "0"], "at least 1"),
])
def test_parameterize_refuses_bad_settings(data, args, message):
    result = harness("parameterize", data("meshes", "sphere.obj"), *args)
    assert result.returncode == 2 and message in result.stderr


def test_parameterize_refuses_torus(data, tmp_path):
    result = harness("parameterize", data("meshes", "bad_input", "torus.obj"), "-o", str(tmp_path / "t.obj"))
    assert result.returncode == 2 and "genus 1" in result.stderr.strip().splitlines()[-1]
    assert not (tmp_path / "t.obj").exists()


def test_bake_writes_an_exr_and_reports_the_round_trip(data, tmp_path):
    from tests.meshdata import load

    out, report_path, remesh = tmp_path / "gim.exr", tmp_path / "r.json", tmp_path / "remesh.obj"
    result = harness("bake", data("meshes", "spot_low_resolution.obj"), "--size", "129", "-o", str(out),
                     "--remesh", str(remesh), "--report", str(report_path))
    assert result.returncode == 0, result.stderr
    assert out.stat().st_size > 129 * 129 * 4
    V, F = load(str(remesh))
    assert len(V) == 129 * 129 - 2 * 129 + 3 and len(F) == 2 * 128 ** 2
    report = json.loads(report_path.read_text())
    assert report["geometry_image"]["size"] == 129 and report["geometry_image"]["psnr"] > 40


@pytest.mark.parametrize("args, message", [(["--size", "100"], "--size must be one of"),
                                           (["--out", "x.png"], "must name an .exr")])
def test_bake_refuses_bad_settings(data, args, message):
    if "--out" not in args:
        args = args + ["--out", "x.exr"]
    result = harness("bake", data("meshes", "sphere.obj"), *args)
    assert result.returncode == 2 and message in result.stderr


def test_compress_then_decode_every_layer(data, tmp_path):
    from addon.core.mesh_chunk import canonical_faces
    from tests.meshdata import load

    stream, report_path = tmp_path / "spot.owv", tmp_path / "r.json"
    result = harness("compress", data("meshes", "spot_low_resolution.obj"), "-o", str(stream), "--size", "129",
                     "--self-contained", "--no-surface-error", "--report", str(report_path))
    assert result.returncode == 0, result.stderr
    layers = json.loads(report_path.read_text())["compression"]["layers"]
    assert [layer["keep"] for layer in layers] == [2, 5, 10, 20]
    V, F = load(data("meshes", "spot_low_resolution.obj"))
    data_bytes = stream.read_bytes()
    for k, layer in enumerate(layers):
        prefix = tmp_path / f"prefix{k}.owv"
        prefix.write_bytes(data_bytes[:layer["bytes"]])
        out = tmp_path / f"layer{k}.obj"
        decoded = harness("decode", str(prefix), "-o", str(out))
        assert decoded.returncode == 0, decoded.stderr
        W, G = load(str(out))
        assert np.array_equal(canonical_faces(G), canonical_faces(F)) and W.shape == V.shape
        d = np.linalg.norm(V.max(0) - V.min(0))
        psnr = 20 * np.log10(d / np.sqrt(np.mean(np.sum((W - V) ** 2, axis=1))))
        assert psnr == pytest.approx(layer["psnr"], abs=0.2)  # 9-digit OBJ output


def test_compress_to_a_rate_picks_the_quantizer_unless_told(data, tmp_path):
    for extra, expected in (([], None), (["--quant-bits", "11"], 11)):
        stream, report_path = tmp_path / "spot.owv", tmp_path / "r.json"
        result = harness("compress", data("meshes", "spot_low_resolution.obj"), "-o", str(stream), "--size", "129",
                         "--bpv", "30", "--no-surface-error", "--report", str(report_path), *extra)
        assert result.returncode == 0, result.stderr
        (layer,) = json.loads(report_path.read_text())["compression"]["layers"]
        assert layer["bpv"] <= 30 and layer["bytes"] == stream.stat().st_size
        assert layer["quant_bits"] == expected if expected else 4 <= layer["quant_bits"] <= 12
        assert f"{layer['quant_bits']}-bit quantizer" in result.stdout


@pytest.mark.parametrize("args, message", [(["--keep", "5,2"], "must increase"), (["--bpv", "-1"], "positive"),
                                           (["--quant-bits", "99"], "between 4 and 30")])
def test_compress_refuses_bad_settings(data, tmp_path, args, message):
    result = harness("compress", data("meshes", "sphere.obj"), "-o", str(tmp_path / "s.owv"), *args)
    assert result.returncode == 2 and message in result.stderr
    assert not (tmp_path / "s.owv").exists()


def test_decode_refuses_truncated_and_non_self_contained_streams(data, tmp_path):
    stream = tmp_path / "s.owv"
    assert harness("compress", data("meshes", "sphere.obj"), "-o", str(stream), "--size", "65",
                   "--no-surface-error").returncode == 0
    result = harness("decode", str(stream), "-o", str(tmp_path / "x.obj"))
    assert result.returncode == 2 and "not self-contained" in result.stderr
    (tmp_path / "t.owv").write_bytes(stream.read_bytes()[:50])
    result = harness("decode", str(tmp_path / "t.owv"), "-o", str(tmp_path / "x.obj"), "--remesh")
    assert result.returncode == 2 and "truncated" in result.stderr
    assert harness("decode", str(stream), "-o", str(tmp_path / "r.obj"), "--remesh").returncode == 0


def test_same_input_gives_byte_identical_streams_across_processes(data, tmp_path):
    streams = []
    for k in range(2):
        out = tmp_path / f"s{k}.owv"
        assert harness("compress", data("meshes", "spot_low_resolution.obj"), "-o", str(out), "--size", "65",
                       "--self-contained", "--no-surface-error").returncode == 0
        streams.append(out.read_bytes())
    assert streams[0] == streams[1]


def test_batch_keeps_going_past_refused_files_and_summarizes(data, tmp_path):
    out = tmp_path / "batch"
    result = harness("batch", data("meshes", "bad_input", "torus.obj"), data("meshes", "sphere.obj"),
                     "--command", "parameterize", "--out", str(out), "--jobs", "2")
    assert result.returncode == 2
    assert result.stderr.strip().splitlines()[-1] == (
        "octawave batch: refused: 1 of 2 inputs failed or were refused (see summary.json)")
    summary = json.loads((out / "summary.json").read_text())
    status = {os.path.basename(r["input"]): (r["status"], r["reason"]) for r in summary["results"]}
    assert status["sphere.obj"] == ("ok", None) and status["torus.obj"][0] == "refused"
    assert "genus 1" in status["torus.obj"][1]
    assert (out / "sphere.obj").exists() and (out / "sphere.json").exists()
    assert "[2/2]" in result.stdout
