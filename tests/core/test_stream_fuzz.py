"""Mutated streams must decode or raise OwvError — never another exception, never a huge allocation."""

import numpy as np
import pytest

from addon.core import compress
from addon.core.geometry_image import bake_geometry_image
from addon.core.octahedral import sphere_to_square
from addon.core.owv_stream import OwvError
from headless.bench.fuzz import mutations
from tests import shapes


@pytest.fixture(scope="module")
def stream():
    V, F = shapes.icosphere(2)
    V = V * np.array([2.0, 1.0, 0.5])
    S = V / np.linalg.norm(V, axis=1, keepdims=True)
    image = bake_geometry_image(V, F, S, 33).positions
    return compress.encode(V, image, 33, keep=(5, 20, 100), mesh=(F, sphere_to_square(S))).data


def test_four_hundred_mutations_never_crash(stream):
    refused = 0
    for kind, candidate in mutations(stream, np.random.default_rng(20261213), 400):
        try:
            decoded = compress.decode(candidate)
            assert decoded.positions.shape == (decoded.header.size ** 2, 3), kind
        except OwvError:
            refused += 1
    assert refused > 300  # most mutations are caught, by the CRC or by a field check
