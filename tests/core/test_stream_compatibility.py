"""Streams written by an earlier build still decode to what they decoded to then.

The files in ``streams/`` were written at format versions 4 to 20 and are never rewritten to
make this test pass (the tolerance, 1e-9, is for other BLAS and SuperLU builds; the quantizer
steps are 3e-4 and up): a failure here means the coefficient order, a chunk layout or a
decoder's arithmetic changed, and streams users already have would decode differently. Only a
deliberate format change (a new ``owv_stream.VERSION``) adds streams of the new version, with
``python -m tests.core.test_stream_compatibility``; the older ones stay.
"""

import sys
from pathlib import Path

import numpy as np
import pytest

from addon.core import compress, int_blocks, owv_stream, sequence_codec
from addon.core.geometry_image import bake_geometry_image
from addon.core.octahedral import sphere_to_square
from addon.core.sequence import sequence_encoder
from tests.conftest import data_path
from tests.core.test_sequence_codec import bent_caps, bumps, jiggle, wobble
from tests.shapes import icosphere

HERE = Path(__file__).parent / "streams"
SUFFIX = {4: "", 5: "_v5", 6: "_v6", 7: "_v7", 8: "_v8", 9: "_v9", 10: "_v10", 11: "_v11", 12: "_v12", 13: "_v13", 14: "_v14", 15: "_v15", 16: "_v16", 17: "_v17", 18: "_v18", 19: "_v19", 20: "_v20"}  # the version 4 files kept their first names
MODELLED = [version for version in owv_stream.READABLE if version >= 9]  # MODL chunks carry the network
POSITIONED = [version for version in owv_stream.READABLE if version >= 11]  # intra layers as predicted positions
BUMPY = [version for version in owv_stream.READABLE if version >= 19]  # ints against the neighbours' in learned codes
JIGGLY = [version for version in owv_stream.READABLE if version >= 20]  # ints in Rice codes by activity


def still(version):
    return HERE / f"ellipsoid_33{SUFFIX[version]}.owv"


def moving(version):
    return HERE / f"wobble_33{SUFFIX[version]}.owv"


def modelled(version):
    return HERE / f"bent_caps_33{SUFFIX[version]}.owv"


def positioned(version):
    return HERE / f"knight_33{SUFFIX[version]}.owv"


def bumpy(version):
    return HERE / f"bumps_33{SUFFIX[version]}.owv"


def jiggly(version):
    return HERE / f"jiggle_33{SUFFIX[version]}.owv"


# FRAM flags of the golden sequence streams: intra at the fine step (9); handles and an image
# layer (6), on smoothed references (22); linear only (0), on smoothed references (16). In the
# version 6 stream layer 1's vertex residuals are a block of Huffman-coded triples; the version
# 7 streams' MESH chunks are Edgebreaker walks; the version 8 sequence has no image layer
# (handles alone: 4, 20), so its MESH chunk sends no unfolded positions; in the version 12 one
# layers 2-4 interpolate their handle offsets (84 = 64 + 16 + 4) where layer 1 is edited onto them;
# from version 13 interpolated offsets are in half steps, and the version 13 knight's layer 1 (68)
# sends its vertex residuals as a block of runs; the version 14 streams' blocks (with varint
# lengths and implied bit counts) are of every kind, and its knight's layer 4 is linear only (0); the
# version 15 wobble's HNDL lists the handles of its edited layer 1 and of its interpolated ones apart;
# the version 16 knight's layers scale the step (128: its intra layer at 16 eighths, the others at 10 and 6);
# the version 17 streams have compact FRAM heads, and the knight's layer 6 sends its vertex residuals in
# codes learned from layer 4 (as in version 18); in the version 18 streams some inter layers send their
# vertex residuals against their neighbours' (32: the wobble's layers 1-4, the knight's 1 and 2), as in version
# 19 (its neighbours earlier by colour, not level), whose bumps stream sends some of those ints in codes learned
# from the layers before; the version 20 streams are the same bytes as version 19's but for the
# version, and its jiggle stream sends vertex ints in Rice codes by activity.
MOVING_FLAGS = {4: [9, 6, 6, 0, 0], 5: [9, 6, 22, 16, 16], 6: [9, 6, 22, 16, 16], 7: [9, 6, 22, 16, 16],
                8: [9, 4, 20, 16, 16], 9: [9, 4, 20, 16, 16], 10: [9, 4, 20, 16, 16], 11: [9, 4, 20, 16, 16],
                12: [9, 4, 84, 84, 84], 13: [9, 4, 84, 84, 84], 14: [9, 4, 84, 84, 84],
                15: [9, 4, 84, 84, 84], 16: [9, 4, 84, 84, 84], 17: [9, 4, 84, 84, 84],
                18: [9, 36, 52, 116, 48], 19: [9, 36, 116, 48, 48], 20: [9, 36, 116, 48, 48]}
POSITIONED_FLAGS = {11: [41, 0, 16, 16, 16], 12: [41, 68, 16, 16, 16], 13: [41, 68, 16, 16, 16], 14: [41, 68, 16, 84, 0],
                    15: [41, 68, 16, 84, 16], 16: [169, 196, 212, 144, 212],
                    17: [169, 128, 212, 128, 212, 144, 144],
                    18: [169, 160, 244, 128, 212, 144, 144],
                    19: [169, 160, 244, 128, 212, 144, 144], 20: [169, 160, 244, 128, 212, 144, 144]}  # 32: intra positions, or inter ints on neighbours'; 68: interpolated
# The layers of the bumps stream (version 19) whose ints, sent against their neighbours', are in learned codes
BUMPY_IN_LEARNED_CODES = {19: {2, 4, 6, 7}, 20: {2, 4, 6, 7}}
# The layers of the jiggle stream (version 20) whose vertex ints are in Rice codes by activity
JIGGLY_BY_ACTIVITY = {20: [2, 3, 4, 5]}


def _decoded_still(data):
    decoded = compress.decode(data, all_layers=True)
    return np.stack(decoded.layer_positions), decoded


@pytest.mark.parametrize("version", owv_stream.READABLE)
def test_a_mesh_stream_decodes_as_it_did(version):
    data = still(version).read_bytes()
    assert data[:4] == owv_stream.MAGIC and owv_stream.version_of(data) == version
    layers, decoded = _decoded_still(data)
    expected = np.load(f"{still(version)}.npz")
    np.testing.assert_allclose(layers, expected["layers"], rtol=0, atol=1e-9)
    np.testing.assert_array_equal(decoded.faces, expected["faces"])
    np.testing.assert_array_equal(decoded.uv, expected["uv"])
    np.testing.assert_allclose(decoded.original_mesh()[0], expected["vertices"], rtol=0, atol=1e-9)


@pytest.mark.parametrize("version", owv_stream.READABLE)
def test_a_sequence_stream_decodes_as_it_did(version):
    data = moving(version).read_bytes()
    assert owv_stream.version_of(data) == version
    decoded = sequence_codec.decode_sequence(data)
    expected = np.load(f"{moving(version)}.npz")
    np.testing.assert_allclose(decoded.frames, expected["frames"], rtol=0, atol=1e-9)
    np.testing.assert_array_equal(decoded.faces, expected["faces"])
    assert decoded.header.mode == "inter" and decoded.header.layers == len(expected["frames"])
    assert decoded.header.smoothing == (0 if version == 4 else sequence_codec.SMOOTHING)
    flags = [sequence_codec._frame_flags(payload, version) for kind, payload, _ in owv_stream.read_chunks(data) if kind == "FRAM"]
    assert flags == MOVING_FLAGS[version]
    assert (decoded.uv is None) == (version >= 8)


@pytest.mark.parametrize("version", MODELLED)
def test_a_model_coded_sequence_stream_decodes_as_it_did_without_training(version, monkeypatch):
    from addon.core import deform, model_layers

    data = modelled(version).read_bytes()
    monkeypatch.setattr(deform, "fit_network", lambda *args, **kwargs: pytest.fail("the decoder trained a network"))
    decoded = sequence_codec.decode_sequence(data)
    expected = np.load(f"{modelled(version)}.npz")
    np.testing.assert_allclose(decoded.frames, expected["frames"], rtol=0, atol=1e-9)
    bodies = [body for kind, body, _ in owv_stream.read_chunks(data) if kind == "MODL"]
    first = model_layers.read(bodies[0], 1, decoded.header.vertices, {}, version)
    assert len(bodies) == 3 and first.start == "network"
    assert first.network.families == ["mexican_hat"] * 3 + ["beta2"] * 2


@pytest.mark.parametrize("version", POSITIONED)
def test_a_sequence_stream_with_predicted_positions_decodes_as_it_did(version):
    data = positioned(version).read_bytes()
    decoded = sequence_codec.decode_sequence(data)
    expected = np.load(f"{positioned(version)}.npz")
    np.testing.assert_allclose(decoded.frames, expected["frames"], rtol=0, atol=1e-9)
    flags = [sequence_codec._frame_flags(payload, version) for kind, payload, _ in owv_stream.read_chunks(data) if kind == "FRAM"]
    assert flags == POSITIONED_FLAGS[version]  # the intra layer's positions predicted across the mesh (32)


def _layers_decoded_through(unpacker, path, monkeypatch):
    """Decode the golden stream at ``path`` as it did, and list the layers whose blocks went
    through ``int_blocks``'s ``unpacker`` (a function of ``blob, count, what, …``)."""
    layers = []
    unpack = getattr(int_blocks, unpacker)
    monkeypatch.setattr(int_blocks, unpacker, lambda blob, count, what, *rest: (
        layers.append(int(what.split()[1])), unpack(blob, count, what, *rest))[1])
    decoded = sequence_codec.decode_sequence(path.read_bytes())
    np.testing.assert_allclose(decoded.frames, np.load(f"{path}.npz")["frames"], rtol=0, atol=1e-9)
    return layers


@pytest.mark.parametrize("version", BUMPY)
def test_a_sequence_stream_with_ints_against_the_neighbours_in_learned_codes_decodes_as_it_did(version, monkeypatch):
    in_learned_codes = _layers_decoded_through("_unpack_learned", bumpy(version), monkeypatch)
    data = bumpy(version).read_bytes()
    flags = [sequence_codec._frame_flags(payload, version) for kind, payload, _ in owv_stream.read_chunks(data) if kind == "FRAM"]
    against = {k for k, f in enumerate(flags) if f & 32 and not f & 1}
    assert against & set(in_learned_codes) == BUMPY_IN_LEARNED_CODES[version]


@pytest.mark.parametrize("version", JIGGLY)
def test_a_sequence_stream_with_ints_by_activity_decodes_as_it_did(version, monkeypatch):
    assert _layers_decoded_through("_unpack_by_activity", jiggly(version), monkeypatch) == JIGGLY_BY_ACTIVITY[version]


@pytest.mark.parametrize("relabelled, reason", [(5, "integer block of unknown kind 32"),
                                                (6, "unknown vertex order kind 2"), (7, "unknown position kind 2"),
                                                (10, "layer 0 has flags 41"), (11, "layer 2 has flags 84"),
                                                (12, "integer block of unknown kind 33"),
                                                (13, "layer 0 chunk is too short"),
                                                (14, "handles chunk has 79 trailing bytes"),
                                                (15, "layer 0 has flags 169"),
                                                (16, "mesh chunk is too short"),
                                                (17, "layer 1 has flags 36"),
                                                (18, "integer block of unknown kind 34"),
                                                (19, "integer block of unknown kind 35")])
def test_a_stream_relabelled_as_an_older_version_is_refused_where_it_uses_what_came_later(relabelled, reason):
    # Huffman blocks came with 6, walked meshes with 7, bare ones with 8, predicted positions
    # with 11, interpolated handle offsets with 12, blocks of runs with 13, varint block lengths with 14,
    # handles by kind with 15, scaled steps with 16, coded Edgebreaker symbols and compact FRAM heads with 17,
    # inter ints against their neighbours' with 18, those ints in learned codes with 19, ints by activity with 20
    source = {10: positioned, 12: positioned, 15: positioned, 18: bumpy, 19: jiggly}.get(relabelled, moving)(relabelled + 1).read_bytes()
    data = source[:4] + relabelled.to_bytes(2, "little") + source[6:]  # the CRCs do not cover the version
    with pytest.raises(owv_stream.OwvError, match=reason):
        sequence_codec.decode_sequence(data)


def _write():
    """Write the streams of the current version and what they decode to (run only for a new
    format version)."""
    from addon.core.mesh_files import read_off
    from addon.core.metrics import bbox_diagonal
    from addon.core.parameterize import parameterize

    version = owv_stream.VERSION
    STILL, MOVING, MODELLED, POSITIONED = still(version), moving(version), modelled(version), positioned(version)
    HERE.mkdir(exist_ok=True)
    V, F = icosphere(2)
    V = V * np.array([2.0, 1.0, 0.5])
    S = V / np.linalg.norm(V, axis=1, keepdims=True)
    image = bake_geometry_image(V, F, S, 33).positions
    data = compress.encode(V, image, 33, keep=(5, 20, 100), mesh=(F, sphere_to_square(S))).data
    STILL.write_bytes(data)
    layers, decoded = _decoded_still(data)
    np.savez_compressed(f"{STILL}.npz", layers=layers, faces=decoded.faces, uv=decoded.uv,
                        vertices=decoded.original_mesh()[0])
    V, F = icosphere(3)
    S = V / np.linalg.norm(V, axis=1, keepdims=True)  # layers 1 and 2 are handle-predicted
    encoded = sequence_encoder(V, F, S, len(V), size=33).encode(wobble(V, layers=5), 3e-4, handle_fraction=0.1)
    MOVING.write_bytes(encoded.data)
    decoded = sequence_codec.decode_sequence(encoded.data)
    np.savez_compressed(f"{MOVING}.npz", frames=decoded.frames, faces=decoded.faces)
    frames, models = bent_caps(V, F)
    pulled = sequence_encoder(V, F, S, len(V), size=33).encode(frames, 1e-5, models=models).data
    MODELLED.write_bytes(pulled)
    np.savez_compressed(f"{MODELLED}.npz", frames=sequence_codec.decode_sequence(pulled).frames)
    V, F = read_off(data_path("meshes", "decimated-knight.off"))  # a real mesh: its intra layer takes positions
    S, _ = parameterize(V, F)
    step = (1e-3 if version < 13 else 3e-3) * bbox_diagonal(V)  # from 13: coarse enough for a block of runs
    layers = 5 if version < 17 else 7  # from 17: long enough for a layer in learned codes
    knight = sequence_encoder(V, F, S, len(V), size=33).encode(wobble(V, layers=layers), step,
                                                              schedule=(16, 10, 6)).data  # from 16: scaled steps
    POSITIONED.write_bytes(knight)
    np.savez_compressed(f"{POSITIONED}.npz", frames=sequence_codec.decode_sequence(knight).frames)
    if version >= 19:
        V, F = icosphere(3)
        bumped = sequence_encoder(V, F, V / np.linalg.norm(V, axis=1, keepdims=True), len(V), size=33).encode(
            bumps(V), 3e-4).data
        bumpy(version).write_bytes(bumped)
        np.savez_compressed(f"{bumpy(version)}.npz", frames=sequence_codec.decode_sequence(bumped).frames)
        print(f"wrote {bumpy(version)} ({len(bumped)} bytes)", file=sys.stderr)
    if version >= 20:
        V, F = icosphere(3)
        jiggled = sequence_encoder(V, F, V / np.linalg.norm(V, axis=1, keepdims=True), len(V), size=33).encode(
            jiggle(V), 3e-4, handle_fraction=0.0).data
        jiggly(version).write_bytes(jiggled)
        np.savez_compressed(f"{jiggly(version)}.npz", frames=sequence_codec.decode_sequence(jiggled).frames)
        print(f"wrote {jiggly(version)} ({len(jiggled)} bytes)", file=sys.stderr)
    print(f"wrote {STILL} ({len(data)} bytes), {MOVING} ({len(encoded.data)} bytes), {MODELLED} "
          f"({len(pulled)} bytes) and {POSITIONED} ({len(knight)} bytes)", file=sys.stderr)


if __name__ == "__main__":
    _write()
