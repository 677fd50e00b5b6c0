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
