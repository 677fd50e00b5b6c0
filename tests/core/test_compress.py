import lzma
import numpy as np
import pytest
import pywt

from addon.core import compress, owv_stream, varint, wavelet_codec
from addon.core.geometry_image import bake_geometry_image
from addon.core.mesh_chunk import canonical_faces
from addon.core.octahedral import sphere_to_square
from addon.core.owv_stream import OwvError
from tests import shapes


@pytest.fixture(scope="module")
def ellipsoid():
    V, F = shapes.icosphere(3)
    V = V * np.array([2.0, 1.0, 0.5])
    S = V / np.linalg.norm(V, axis=1, keepdims=True)
    return V, F, S, bake_geometry_image(V, F, S, 65).positions


def test_varints_round_trip_and_refuse_garbage():
    values = np.array([0, 1, 127, 128, 2 ** 35, 2 ** 63 - 1], dtype=np.uint64)
    assert varint.decode(varint.encode(values), len(values)).tolist() == values.tolist()
    signed = np.array([0, -1, 1, -2, 7, -2 ** 40])
    assert varint.unzigzag(varint.zigzag(signed)).tolist() == signed.tolist()
    with pytest.raises(ValueError):
        varint.decode(b"\x80\x80", 1)


@pytest.mark.parametrize("length", [0, 1, 4096, 4097, 70_000])
def test_packing_finds_matches_across_the_whole_input(length):
    half = np.random.default_rng(length).integers(0, 256, length // 2, dtype=np.uint8).tobytes()
    raw = half + half + b"\0" * (length % 2)  # the second half: one match, half the input back
    packed = varint.pack(raw)
    assert varint.unpack(packed, length) == raw
    assert len(packed) <= 0.55 * length + 64
    if length:
        with pytest.raises(ValueError):
            varint.unpack(packed, length - 1)


def test_packing_a_blob_beyond_the_largest_dictionary():
    raw = bytes(9 << 20)
    assert varint.unpack(varint.pack(raw), len(raw)) == raw


@pytest.mark.parametrize("width, spread, bound", [(1, 1.5, 1.0), (2, 40.0, 0.95), (4, 300.0, 1.0)])
def test_integer_blocks_pack_no_larger_with_literals_placed_in_their_integers(width, spread, bound):
    """Against preset 6's own literal settings (lc = 3, pb = 2), which decoders keep: LZMA2
    carries the settings, so only the size changes. 2-byte values spanning hundreds (a coarse
    layer's) gain most: their high bytes, nearly all 0x00 or 0xFF, get literal statistics of their own."""
    rng = np.random.default_rng(width)
    values = np.rint(rng.laplace(0.0, spread, 30_000))
    raw = (np.clip(values, -127, 127) if width == 1 else values).astype(f"<i{width}").tobytes()
    packed = varint.pack(raw, width)
    assert varint.unpack(packed, len(raw)) == raw
    assert len(packed) <= bound * len(lzma.compress(raw, format=lzma.FORMAT_RAW, filters=varint._FILTERS))


def test_packing_refuses_an_integer_width_it_has_no_settings_for():
    with pytest.raises(ValueError, match="3 bytes"):
        varint.pack(bytes(6), 3)


def test_full_layer_is_lossless_up_to_the_quantizer(ellipsoid):
    V, F, S, image = ellipsoid
    encoded = compress.encode(V, image, 65, keep=(5, 100), quant_bits=16)
    decoded = compress.decode(encoded.data)
    step = encoded.header.step
    lay = wavelet_codec.layout(65)
    centre = encoded.header.centre
    quantized = np.rint(wavelet_codec.analyze(image, lay, centre) / step) * step
    assert np.allclose(decoded.positions, wavelet_codec.synthesize(quantized, lay, centre), atol=1e-9)
    assert np.abs(decoded.positions - image).max() < 4 * step


@pytest.mark.parametrize("size, wavelet", [(257, "bior4.4"), (65, "db2"), (64, "haar")])
def test_synthesis_skipping_empty_subbands_is_pywts_image_bit_for_bit(size, wavelet):
    lay = wavelet_codec.layout(size, wavelet)
    rng = np.random.default_rng(size)
    parts = np.split(rng.normal(size=lay.count) * (rng.random(lay.count) < 0.05), lay.ends[:-1])
    for part in parts[2::2]:  # whole subbands empty, as in a sequence's residuals, including all of a level
        part[:] = 0
    parts[-2][:] = 0
    bands = [part.reshape(h, w, 3) for part, (h, w) in zip(parts, lay.shapes)]
    expected = pywt.waverec2([bands[0]] + [tuple(bands[i:i + 3]) for i in range(1, len(bands), 3)], wavelet,
                             mode="symmetric", axes=(0, 1))[:size, :size].reshape(-1, 3) + 0.5
    np.testing.assert_array_equal(wavelet_codec.synthesize(np.concatenate(parts), lay, 0.5), expected)


def test_every_layer_decodes_from_its_prefix_and_refines(ellipsoid):
    V, F, S, image = ellipsoid
    encoded = compress.encode(V, image, 65)
    errors = []
    for k, end in enumerate(encoded.layer_ends):
        decoded = compress.decode(encoded.data[:end])
        assert decoded.layers == k + 1
        errors.append(np.sqrt(np.mean((decoded.positions - image) ** 2)))
        assert np.array_equal(compress.decode(encoded.data, layer=k).positions, decoded.positions)
    assert all(b < a for a, b in zip(errors, errors[1:]))
    assert encoded.layer_ends == sorted(encoded.layer_ends)


def test_self_contained_stream_rebuilds_the_original_mesh(ellipsoid):
    V, F, S, image = ellipsoid
    encoded = compress.encode(V, image, 65, mesh=(F, sphere_to_square(S)))
    V_out, F_out = compress.decode(encoded.data).original_mesh()
    assert np.array_equal(canonical_faces(F_out), canonical_faces(F)) and V_out.shape == V.shape
    assert np.sqrt(np.mean(np.sum((V_out - V) ** 2, axis=1))) < 0.02


def test_deterministic(ellipsoid):
    V, F, S, image = ellipsoid
    assert compress.encode(V, image, 65).data == compress.encode(V, image, 65).data


@pytest.mark.parametrize("cut", [0, 5, 7, 20, -1, -3])
def test_truncation_inside_a_chunk_is_refused(ellipsoid, cut):
    V, F, S, image = ellipsoid
    data = compress.encode(V, image, 65).data
    with pytest.raises(OwvError):
        compress.decode(data[:cut] if cut >= 0 else data[:len(data) + cut])


def test_bit_flips_are_caught_by_the_crc(ellipsoid):
    V, F, S, image = ellipsoid
    data = bytearray(compress.encode(V, image, 65).data)
    for position in (10, 40, len(data) // 2, len(data) - 6):
        flipped = bytearray(data)
        flipped[position] ^= 0x10
        with pytest.raises(OwvError):
            compress.decode(bytes(flipped))


def test_hostile_header_is_refused_without_allocating():
    import struct

    header = compress.StreamHeader(65537, "bior4.4", 4, 1.0, np.zeros(3), np.zeros(3), np.ones(3), 10, [100.0])
    with pytest.raises((OwvError, struct.error)):
        compress.decode(owv_stream.header_bytes() + owv_stream.chunk("HEAD", compress._header_payload(header)))
    header = compress.StreamHeader(65, "bior4.4", 2, 1.0, np.zeros(3), np.zeros(3), np.ones(3), 10 ** 9, [100.0])
    with pytest.raises(OwvError, match="vertices"):
        compress.decode(owv_stream.header_bytes() + owv_stream.chunk("HEAD", compress._header_payload(header)))


def test_bad_settings():
    V, F = shapes.octahedron()
    image = np.zeros((65 * 65, 3))
    with pytest.raises(ValueError, match="increase"):
        compress.encode(V, image, 65, keep=(10, 5))
    with pytest.raises(ValueError, match="quantizer"):
        compress.encode(V, image, 65, quant_bits=2)
    with pytest.raises(ValueError, match="wavelet"):
        compress.encode(V, image, 65, wavelet="nope")
