"""Cancelling a long operator (Esc, or ``cancel_at`` from scripts) changes nothing, at any point;
the worker-thread job reports refusals and hands unexpected errors to the main thread."""

import threading
import time

import bpy
import numpy as np
import pytest

from addon.blender import mesh_bridge
from addon.operators.jobs import Cancelled, Job, Task
from tests import shapes
from tests.blender.helpers import fingerprint, mesh_object


class Reports:
    def __init__(self):
        self.lines = []

    def report(self, kind, message):
        self.lines.append((next(iter(kind)), message))


@pytest.fixture
def ready(scene):
    """A parameterized, baked capsule with handles, a bent shape key and a second shape key."""
    V, F = shapes.icosphere(3)
    obj = mesh_object(V * np.array([0.5, 0.5, 2.0]), F, "Capsule")
    top = np.flatnonzero(V[:, 2] > 0.8)
    mesh_bridge.set_vertex_group(obj, "OW Handles", np.concatenate([top, np.flatnonzero(V[:, 2] < -0.8)]))
    bent = mesh_bridge.vertex_positions(obj.data)
    bent[top] += [0.6, 0.0, -0.2]
    mesh_bridge.write_shape_key(obj, "Basis", mesh_bridge.vertex_positions(obj.data))
    mesh_bridge.write_shape_key(obj, "Bent", bent)
    assert bpy.ops.octawave.parameterize(add_shape_key=False) == {"FINISHED"}
    assert bpy.ops.octawave.bake_geometry_image(size="65") == {"FINISHED"}
    return obj


OPERATORS = {
    "parameterize": lambda path: bpy.ops.octawave.parameterize,
    "bake": lambda path: lambda *how, **kw: bpy.ops.octawave.bake_geometry_image(*how, size="129", add_remesh=True,
                                                                                 **kw),
    "compress": lambda path: lambda *how, **kw: bpy.ops.octawave.compress(*how, filepath=path, size="65",
                                                                          measure_surface=False, **kw),
    "deform": lambda path: lambda *how, **kw: bpy.ops.octawave.deform(*how, target_name="Bent", layers=3, **kw),
    "sequence": lambda path: lambda *how, **kw: bpy.ops.octawave.compress_sequence(*how, filepath=path,
                                                                                   target_psnr=50.0, **kw),
}


@pytest.mark.parametrize("name", sorted(OPERATORS))
@pytest.mark.parametrize("at", [0.0, 0.5, 0.99])
def test_a_cancelled_run_leaves_scene_and_files_as_they_were(ready, tmp_path, name, at):
    path = str(tmp_path / "out.owv")
    before = fingerprint(reports=True)
    run = OPERATORS[name](path)
    assert run(cancel_at=at) == {"CANCELLED"}
    assert fingerprint(reports=True) == before
    assert list(tmp_path.iterdir()) == []
    assert run() == {"FINISHED"}  # and the same settings, uncancelled, do change it
    assert fingerprint(reports=True) != before


@pytest.mark.parametrize("name", sorted(OPERATORS))
def test_invoke_in_background_runs_the_same_job_to_the_end(ready, tmp_path, name):
    assert bpy.app.background  # no window: invoke waits for the job instead of going modal
    before = fingerprint(reports=True)
    assert OPERATORS[name](str(tmp_path / "out.owv"))("INVOKE_DEFAULT") == {"FINISHED"}
    assert fingerprint(reports=True) != before


def test_job_cancelled_from_another_thread_stops_inside_the_computation():
    started, stopped_at = threading.Event(), []

    def compute(progress):
        started.set()
        for i in range(10_000):
            try:
                progress(i / 10_000, f"step {i}")
            except Cancelled:
                stopped_at.append(i)
                raise
            time.sleep(0.001)
        return "finished"

    job = Job([Task("slow", compute, lambda result: result)], (ValueError,))
    job.start()
    assert started.wait(5)
    job.cancel()
    job.wait()
    reports = Reports()
    assert job.finish(reports) == {"CANCELLED"}
    assert stopped_at and stopped_at[0] < 10_000
    assert reports.lines == [("WARNING", "Cancelled: nothing was changed")]


def test_job_reports_refusals_per_task_and_applies_the_rest():
    applied = []

    def refuse(progress):
        raise ValueError("not genus 0")

    job = Job([Task("a", refuse, applied.append), Task("b", lambda progress: 2, lambda r: applied.append(r) or "ok")],
              (ValueError,))
    job.start()
    job.wait()
    reports = Reports()
    assert job.finish(reports) == {"FINISHED"}
    assert applied == [2]
    assert reports.lines == [("ERROR", "a: not genus 0"), ("INFO", "b: ok")]
    assert job.fraction == 1.0


def test_job_hands_an_unexpected_error_to_the_main_thread_and_applies_nothing():
    applied = []
    job = Job([Task("a", lambda progress: 1, applied.append), Task("b", lambda progress: 1 / 0, applied.append)],
              (ValueError,))
    job.start()
    job.wait()
    with pytest.raises(ZeroDivisionError):
        job.finish(Reports())
    assert applied == []
