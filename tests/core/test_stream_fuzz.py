"""Mutated streams must decode or raise OwvError — never another exception, never a huge allocation."""

import struct
import zlib

import numpy as np
import pytest

from addon.core import compress, owv_stream
from addon.core.geometry_image import bake_geometry_image
from addon.core.octahedral import sphere_to_square
from addon.core.owv_stream import OwvError
from tests import shapes


@pytest.fixture(scope="module")
def stream():
    V, F = shapes.icosphere(2)
    V = V * np.array([2.0, 1.0, 0.5])
    S = V / np.linalg.norm(V, axis=1, keepdims=True)
    image = bake_geometry_image(V, F, S, 33).positions
    return compress.encode(V, image, 33, keep=(5, 20, 100), mesh=(F, sphere_to_square(S))).data


def reseal(data):
    """Recompute every chunk's CRC, so mutations reach the field checks behind it."""
    out, offset = bytearray(data[:6]), 6
    while offset + 12 <= len(data):
        (length,) = struct.unpack_from("<I", data, offset + 4)
        end = offset + 8 + length
        if end + 4 > len(data):
            out += data[offset:]
            return bytes(out)
        body = data[offset:end]
        out += body + struct.pack("<I", zlib.crc32(body[:4] + body[8:]))
        offset = end + 4
    return bytes(out + data[offset:])


def mutate(data, rng):
    data = bytearray(data)
    kind = rng.integers(5)
    if kind == 0:
        return bytes(data[:rng.integers(len(data))])
    if kind == 1:
        for _ in range(rng.integers(1, 8)):
            data[rng.integers(len(data))] ^= 1 << int(rng.integers(8))
        return bytes(data)
    if kind == 2:
        for _ in range(rng.integers(1, 4)):
            data[rng.integers(6, len(data))] = int(rng.integers(256))
        return reseal(bytes(data))
    if kind == 3:
        chunks = owv_stream.read_chunks(bytes(data))
        pieces = [owv_stream.chunk(k, p) for k, p, _ in chunks]
        order = rng.permutation(len(pieces))
        return owv_stream.header_bytes() + b"".join(pieces[i] for i in order)
    payload = rng.integers(0, 256, size=int(rng.integers(0, 64)), dtype=np.uint8).tobytes()
    return owv_stream.header_bytes() + owv_stream.chunk("HEAD", payload) + bytes(data[6:])


def test_four_hundred_mutations_never_crash(stream):
    rng = np.random.default_rng(20261213)
    outcomes = {"decoded": 0, "refused": 0}
    for _ in range(400):
        candidate = mutate(stream, rng)
        try:
            decoded = compress.decode(candidate)
            assert decoded.positions.shape == (decoded.header.size ** 2, 3)
            outcomes["decoded"] += 1
        except OwvError:
            outcomes["refused"] += 1
    assert outcomes["refused"] > 200  # most mutations are caught, by the CRC or by a field check
