"""Rate control of the progressive codec: targets in bpv or psnr, and its choice of quantizer."""

import numpy as np
import pytest

from addon.core import compress
from addon.core.geometry_image import bake_geometry_image
from addon.core.layers import TARGET_QUANT_BITS, compress_surface
from addon.core.metrics import bits_per_vertex
from tests import shapes


@pytest.fixture(scope="module")
def bumpy():
    V, F = shapes.icosphere(4)
    S = V / np.linalg.norm(V, axis=1, keepdims=True)
    V = S * (1 + 0.15 * np.sin(5 * S[:, [0]]) * np.cos(3 * S[:, [1]])) * np.array([2.0, 1.0, 0.7])
    return V, F, S


def test_a_rate_target_keeps_the_most_coefficients_that_fit(bumpy):
    V, F, S = bumpy
    encoded, (layer,), _ = compress_surface(V, F, S, 65, quant_bits=10, target_bpv=6.0, samples=0)
    assert layer["bpv"] <= 6.0 and layer["bytes"] == len(encoded.data) and layer["quant_bits"] == 10
    image = bake_geometry_image(V, F, S, 65).positions
    same = compress.encode(V, image, 65, keep=[100.0], quant_bits=10, counts=[layer["coefficients"]])
    assert same.data == encoded.data  # this is the image compress_surface coded
    one_more = compress.encode(V, image, 65, keep=[100.0], quant_bits=10, counts=[layer["coefficients"] + 1])
    assert bits_per_vertex(len(one_more.data), len(V)) > 6.0  # the byte count used in the search is exact


def test_without_a_quantizer_the_rate_control_picks_the_best_one(bumpy):
    V, F, S = bumpy
    _, (auto,), _ = compress_surface(V, F, S, 65, target_bpv=6.0, samples=0)
    assert auto["bpv"] <= 6.0 and auto["quant_bits"] in TARGET_QUANT_BITS
    for bits in (8, 12):
        _, (fixed,), _ = compress_surface(V, F, S, 65, quant_bits=bits, target_bpv=6.0, samples=0)
        assert auto["psnr"] >= fixed["psnr"]
    _, (auto,), _ = compress_surface(V, F, S, 65, target_psnr=45.0, samples=0)
    _, (fixed,), _ = compress_surface(V, F, S, 65, quant_bits=12, target_psnr=45.0, samples=0)
    assert auto["psnr"] >= 45.0 and auto["bytes"] <= fixed["bytes"]


def test_unreachable_targets_are_refused(bumpy):
    V, F, S = bumpy
    with pytest.raises(ValueError, match="below what the stream's header alone costs"):
        compress_surface(V, F, S, 65, target_bpv=0.01, samples=0)
    with pytest.raises(ValueError, match="out of reach at this image size"):
        compress_surface(V, F, S, 65, target_psnr=150.0, samples=0)
