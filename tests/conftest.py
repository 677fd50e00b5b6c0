import os

import pytest

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DATA = os.environ.get("OCTAWAVE_DATA", os.path.join(os.path.dirname(REPO), "shared", "data"))

GOOD_MESHES = [
    "armadillo.obj", "bunny.obj", "cow.off", "decimated-knight.off", "decimated-max.obj",
    "fandisk.off", "horse.ply", "sphere.obj", "spot_low_resolution.obj",
]


def data_path(*parts):
    path = os.path.join(DATA, *parts)
    if not os.path.exists(path):
        pytest.fail(f"shared data missing: {path} (set OCTAWAVE_DATA to the shared data folder)")
    return path


@pytest.fixture(scope="session")
def data():
    return data_path


def pytest_sessionfinish(session, exitstatus):
    session.config.octawave_exit_status = int(exitstatus)


def pytest_unconfigure(config):
    """Leave without finalizing the bpy module: after Blender's own Python add-ons ran (the glTF
    importer and exporter), the 4.2 module segfaults in interpreter shutdown, which would turn
    a passing run into exit code 139. Everything is reported and written by now."""
    import sys

    bpy = sys.modules.get("bpy")
    if bpy is None or not hasattr(config, "octawave_exit_status"):
        return
    from headless.launch import in_blender_binary

    if not in_blender_binary():
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(config.octawave_exit_status)
