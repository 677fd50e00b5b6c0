"""The sequence codec on a small sphere whose sphere map is itself: hand-checkable properties."""

import struct
from pathlib import Path

import numpy as np
import pytest

from addon.core import int_blocks, mesh_chunk, owv_stream, varint
from addon.core import sequence_handles as sh
from addon.core import sequence_codec as sc
from addon.core.bake import readback_matrix_uv
from addon.core.close_holes import close_holes, fill_matrix
from addon.core.mesh_chunk import canonical_faces
from addon.core.metrics import bbox_diagonal, sequence_errors
from addon.core.owv_stream import OwvError
from addon.core.sequence import check_frames, compress_sequence, sequence_encoder
from headless.bench import fuzz
from tests.core.test_int_blocks import sparse_triples
from tests.shapes import icosphere

STREAMS = Path(__file__).parent / "streams"  # golden streams (test_stream_compatibility)


@pytest.fixture(scope="module")
def sphere():
    V, F = icosphere(3)
    return V, F, V / np.linalg.norm(V, axis=1, keepdims=True)


def wobble(V, layers=8):
    """A smooth deformation: each layer squashes and twists the sphere a little more."""
    frames = []
    for k in range(layers):
        t = k / max(layers - 1, 1)
        angle = 0.6 * t * V[:, 2]
        x = np.cos(angle) * V[:, 0] - np.sin(angle) * V[:, 1]
        y = np.sin(angle) * V[:, 0] + np.cos(angle) * V[:, 1]
        frames.append(np.column_stack([x * (1 + 0.2 * t), y, V[:, 2] * (1 - 0.15 * t) + 0.3 * t]))
    return np.stack(frames)


@pytest.fixture(scope="module")
def encoder(sphere):
    V, F, S = sphere
    return sequence_encoder(V, F, S, len(V), size=33)


def test_image_size_grows_with_the_vertex_count():
    assert sc.image_size_for(100) == 33
    assert sc.image_size_for(2904) == 65  # DESIGN: a 2,904-vertex mesh is about 65²
    assert sc.image_size_for(5261) == 129


def test_unfolded_positions_are_sent_at_a_quarter_pixel_and_read_back_as_decoded(sphere, encoder):
    encoded, _ = encoder._encode(wobble(sphere[0]), 1e-3)  # keeping its image layers (encode drops them here)
    assert any(info.image_ratio for info in encoded.layers)
    decoded = sc.decode_sequence(encoded.data)
    levels = 2 ** mesh_chunk.uv_bits_for(33) - 1  # 255 levels across the 32 pixels of a 33² image
    assert np.allclose(np.rint((decoded.uv + 1) / 2 * levels), (decoded.uv + 1) / 2 * levels, atol=1e-9)
    np.testing.assert_array_equal(encoder.R.toarray(), readback_matrix_uv(decoded.uv, 33).toarray())


def test_a_stream_whose_image_layers_save_less_than_the_positions_cost_drops_both(sphere, encoder):
    """Here the image layers save 57 bytes by the estimate and the positions cost 694: the
    stream comes without either, smaller, and decodes to the same faces without positions."""
    frames = wobble(sphere[0])
    with_images, saved_bits = encoder._encode(frames, 1e-3)
    positions = len(encoder.mesh_payload) - len(encoder.bare_mesh_payload)
    assert any(info.image_ratio for info in with_images.layers) and saved_bits < 8 * positions
    encoded = encoder.encode(frames, 1e-3)
    assert not any(info.image_ratio for info in encoded.layers) and len(encoded.data) < len(with_images.data)
    assert encoded.mesh_bytes == len(encoder.bare_mesh_payload) + 12 == with_images.mesh_bytes - positions
    decoded = sc.decode_sequence(encoded.data)
    assert decoded.uv is None
    np.testing.assert_array_equal(decoded.faces, sc.decode_sequence(with_images.data).faces)
    np.testing.assert_array_equal(decoded.frames, encoded.decoded)
    assert encoder.encode(frames, 1e-3).data == encoded.data  # deterministic
    for layer in encoded.layers:  # every prefix ending at a layer still decodes
        assert len(sc.decode_sequence(encoded.data[:layer.end]).frames) == layer.index + 1


def test_coding_with_image_layers_stops_once_they_cannot_pay_for_the_positions(sphere, encoder):
    frames = wobble(sphere[0])
    with_images, saved_bits = encoder._encode(frames, 1e-3)  # no bar: every layer coded
    assert with_images is not None and saved_bits > 0
    # the first two inter layers' savings, at twice their rate over all layers, stay below the bar
    gave_up, saved_early = encoder._encode(frames, 1e-3, give_up_below=10 ** 9)
    assert gave_up is None and 0 < saved_early <= saved_bits
    plain, _ = encoder._encode(frames, 1e-3, image_ratios=())
    assert encoder.encode(frames, 1e-3).data == plain.data


def test_a_pass_without_image_layers_takes_the_intra_layers_the_first_coded_without_one(sphere, encoder,
                                                                                       monkeypatch):
    """An intra layer is coded from its frame alone; here layer 1 takes an image part, so the
    sequence is coded twice, and intra layers 0 and 4 once each."""
    frames = wobble(sphere[0])
    with_images, _ = encoder._encode(frames, 1e-3, key_interval=4)
    assert [info.image_ratio > 0 for info in with_images.layers] == [False, True] + [False] * 6
    plain, _ = encoder._encode(frames, 1e-3, key_interval=4, image_ratios=())
    coded, code_residual = [], sc.SequenceEncoder._code_residual
    monkeypatch.setattr(sc.SequenceEncoder, "_code_residual",
                        lambda self, k, intra, *a, **kw: coded.append((k, intra)) or code_residual(self, k, intra, *a, **kw))
    encoded = encoder.encode(frames, 1e-3, key_interval=4)
    assert encoded.dropped_images and encoded.data == plain.data
    assert sorted(k for k, intra in coded if intra) == [0, 4]


def test_an_image_layer_in_a_stream_without_positions_is_refused(sphere, encoder):
    with_images, _ = encoder._encode(wobble(sphere[0]), 1e-3)
    chunks = owv_stream.read_chunks(with_images.data)
    forged = owv_stream.header_bytes() + b"".join(
        owv_stream.chunk(kind, encoder.bare_mesh_payload if kind == "MESH" else payload) for kind, payload, _ in chunks)
    with pytest.raises(OwvError, match="has an image part, but the stream sends no unfolded positions"):
        sc.decode_sequence(forged)


def test_decoder_reproduces_the_encoders_layers_exactly(sphere, encoder):
    frames = wobble(sphere[0])
    encoded = encoder.encode(frames, 1e-3)
    decoded = sc.decode_sequence(encoded.data)
    np.testing.assert_array_equal(decoded.frames, encoded.decoded)
    np.testing.assert_array_equal(canonical_faces(decoded.faces), canonical_faces(sphere[1]))
    assert decoded.header.layers == len(frames) and encoded.layers[-1].end == len(encoded.data)


@pytest.mark.parametrize("mode", sc.MODES)
@pytest.mark.parametrize("step", [1e-2, 1e-4])
def test_every_coordinate_is_within_the_error_bound(sphere, encoder, mode, step):
    """The per-vertex residual layer quantizes what is left, whatever the prediction and image did."""
    frames = wobble(sphere[0])
    decoded = sc.decode_sequence(encoder.encode(frames, step, mode=mode).data).frames
    error = np.abs(decoded - frames)
    assert error.max() <= sc.ERROR_BOUND * step * (1 + 1e-6)
    assert error.max() > 0.4 * step  # the bound is tight, not vacuous


@pytest.fixture(scope="module")
def knight():
    """A real 502-vertex mesh, its sphere map and a wobble of it: unlike a sphere's, its rest
    layer costs less as predicted positions than as an image part and per-vertex residuals."""
    from addon.core.mesh_files import read_off
    from addon.core.parameterize import parameterize
    from tests.conftest import data_path

    V, F = read_off(data_path("meshes", "decimated-knight.off"))
    return V, F, parameterize(V, F)[0], wobble(V, layers=5)


@pytest.mark.parametrize("mode", sc.MODES)
def test_intra_layers_send_predicted_positions_when_smaller(knight, mode):
    V, F, S, frames = knight
    step = 1e-3 * bbox_diagonal(V)
    encoded = sequence_encoder(V, F, S, len(V), size=33).encode(frames, step, mode=mode)
    intra = [k for k, info in enumerate(encoded.layers) if info.intra]
    flags = [sc._frame_flags(payload) for kind, payload, _ in owv_stream.read_chunks(encoded.data) if kind == "FRAM"]
    assert all(flags[k] & sc._POSITIONS for k in intra) and len(intra) == (1 if mode == "inter" else 5)
    decoded = sc.decode_sequence(encoded.data).frames
    np.testing.assert_array_equal(decoded, encoded.decoded)
    fine = sc.KEY_STEP_RATIO if mode == "inter" else 1.0
    error = np.abs(decoded[intra] - frames[intra])
    assert 0.45 * fine * step < error.max() <= 0.5 * fine * step * (1 + 1e-9)  # rounded, not dead-zoned


def test_a_mesh_with_too_many_levels_codes_its_intra_layers_as_before(knight, monkeypatch):
    V, F, S, frames = knight
    data = (Path(__file__).parent / "streams" / f"knight_33_v{owv_stream.VERSION}.owv").read_bytes()
    monkeypatch.setattr(mesh_chunk, "max_levels", lambda n: 3)  # the knight has more
    encoded = sequence_encoder(V, F, S, len(V), size=33).encode(frames, 1e-3 * bbox_diagonal(V))
    assert [sc._frame_flags(p) for k, p, _ in owv_stream.read_chunks(encoded.data) if k == "FRAM"][0] == 9
    with pytest.raises(OwvError, match="more than 3 breadth-first levels"):
        sc.decode_sequence(data)


def test_a_mesh_whose_colouring_takes_too_many_rounds_sends_its_inter_ints_as_they_are(sphere, monkeypatch):
    V, F, S = sphere
    data = (Path(__file__).parent / "streams" / f"bumps_33_v{owv_stream.VERSION}.owv").read_bytes()
    assert _neighbour_weights(data)
    monkeypatch.setattr(mesh_chunk, "max_levels", lambda n: 2)  # the sphere's colouring takes more rounds
    encoded = sequence_encoder(V, F, S, len(V), size=33).encode(bumps(V), 3e-4)
    assert not _neighbour_weights(encoded.data)
    np.testing.assert_array_equal(sc.decode_sequence(encoded.data).frames, encoded.decoded)
    with pytest.raises(OwvError, match="colouring of its mesh that takes more than 2 rounds"):
        sc.decode_sequence(data)


def test_dead_zone_by_hand():
    x = np.array([-1.7, -0.66, -0.6, 0.0, 0.64, 0.66, 1.2, 1.66, 2.5])
    np.testing.assert_array_equal(sc._dead_zone(x, 0.65), [-2, -1, 0, 0, 0, 1, 1, 2, 2])


def test_inter_costs_less_than_intra_on_a_smooth_motion(sphere, encoder):
    frames = wobble(sphere[0], layers=12)
    inter = encoder.encode(frames, 1e-3, mode="inter")
    intra = encoder.encode(frames, 1e-3, mode="intra")
    assert len(inter.data) < 0.6 * len(intra.data)
    assert all(layer.intra for layer in intra.layers)
    assert [layer.intra for layer in inter.layers] == [True] + [False] * 11


def test_a_layer_repeating_an_earlier_one_costs_almost_nothing(sphere, encoder):
    frames = wobble(sphere[0], layers=4)
    frames = np.concatenate([frames, frames[1:2]])  # layer 4 = layer 1: inside the span of the references
    encoded = encoder.encode(frames, 1e-4)
    assert encoded.layers[4].bytes < 0.25 * encoded.layers[3].bytes


def test_key_interval_makes_groups_that_decode_on_their_own(sphere, encoder):
    frames = wobble(sphere[0], layers=9)
    encoded = encoder.encode(frames, 1e-3, key_interval=4)
    assert [layer.intra for layer in encoded.layers] == [k % 4 == 0 for k in range(9)]
    for k in (4, 8):
        assert sc._reference_indices(k + 1, encoded.header)[0] == k
    prefix = encoded.data[:encoded.layers[5].end]  # a prefix ending at a layer decodes to that many layers
    partial = sc.decode_sequence(prefix).frames
    np.testing.assert_array_equal(partial, encoded.decoded[:6])


def test_a_step_schedule_scales_each_layer_and_decodes_as_encoded(sphere, encoder):
    """Each layer sends its step in eighths of the header's; every inter coordinate stays within
    the dead zone of its own layer's step, and the decoder reproduces the encoder's layers."""
    frames, step = wobble(sphere[0], layers=6), 3e-4
    encoded = encoder.encode(frames, step, schedule=(16, 10, 6))
    heads = [(body[0], body[2]) for kind, body, _ in owv_stream.read_chunks(encoded.data) if kind == "FRAM"]
    assert all(flags & 128 for flags, _ in heads) and [eighths for _, eighths in heads] == [16, 10, 6, 10, 6, 10]
    assert encoded.schedule == (16, 10, 6)
    np.testing.assert_array_equal(sc.decode_sequence(encoded.data).frames, encoded.decoded)
    worst = np.abs(encoded.decoded - frames).max(axis=(1, 2))[1:] / (step * np.array([10, 6, 10, 6, 10]) / 8)
    assert np.all(worst <= sc.ERROR_BOUND + 1e-9) and worst.max() > 0.4
    plain = encoder.encode(frames, step)
    assert plain.data == encoder.encode(frames, step, schedule=(8, 8, 8)).data
    assert not any(body[0] & 128 for kind, body, _ in owv_stream.read_chunks(plain.data) if kind == "FRAM")
    for schedule in ((8, 8), (8, 0, 8), (8, 8, 65)):
        with pytest.raises(ValueError, match="step schedule"):
            encoder.encode(frames, step, schedule=schedule)


@pytest.mark.parametrize("eighths", [0, 8, 65])
def test_a_layer_step_out_of_range_is_refused(sphere, encoder, eighths):
    encoded = encoder.encode(wobble(sphere[0], layers=3), 3e-4, schedule=(16, 10, 6))

    def forge(kind, body):
        return kind, body[:2] + bytes([eighths]) + body[3:] if kind == "FRAM" and body[1] == 2 else body

    with pytest.raises(OwvError, match=f"layer 2 scales its step by {eighths} eighths"):
        sc.decode_sequence(_rebuilt(encoded.data, forge))


def _neighbour_weights(data):
    """{layer: the weight byte} of the inter layers that send their ints against their neighbours'."""
    return {body[1]: body[2] for kind, body, _ in owv_stream.read_chunks(data)
            if kind == "FRAM" and body[0] & 32 and not body[0] & (1 | 128)}


def test_inter_ints_against_their_neighbours_are_sent_only_where_smaller(sphere, encoder, monkeypatch):
    """At a fine step the layers' residuals are smooth along the surface: some inter layers send
    their ints against the mean of their earlier neighbours' (flag 32 and the weight byte), the
    decoder gets the same layers, and the stream is shorter than without."""
    frames, step = wobble(sphere[0]), 3e-5
    encoded = encoder.encode(frames, step)
    weights = _neighbour_weights(encoded.data)
    assert weights and set(weights.values()) <= set(sc.NEIGHBOUR_WEIGHTS)
    np.testing.assert_array_equal(sc.decode_sequence(encoded.data).frames, encoded.decoded)
    monkeypatch.setattr(sc, "NEIGHBOUR_WEIGHTS", ())
    plain = encoder.encode(frames, step)
    assert not _neighbour_weights(plain.data) and len(encoded.data) < 0.98 * len(plain.data)


def bumps(V, layers=8, seed=1, count=3, width=0.2, height=0.02):
    """Layers (layers, n, 3) of a sphere with ``count`` bumps at random places, new ones in each
    layer: residuals smooth along the surface and zero away from the bumps."""
    rng = np.random.default_rng(seed)
    frames = [V]
    for _ in range(layers - 1):
        centres = rng.normal(size=(count, 3))
        centres /= np.linalg.norm(centres, axis=1, keepdims=True)
        squared = ((V[:, None] - centres[None]) ** 2).sum(axis=2)
        frames.append(V * (1 + height * np.exp(-squared / width ** 2).sum(axis=1))[:, None])
    return np.stack(frames)


def test_ints_against_the_neighbours_take_codes_learned_from_such_ints(sphere, encoder, monkeypatch):
    """Format 19: layers sending their ints against their neighbours' may send them in codes
    counted over the group's earlier such ints; the stream is shorter than with those codes
    never learned, and a version 18 decoder does not know them."""
    frames, step = bumps(sphere[0]), 3e-4
    encoded = encoder.encode(frames, step)
    np.testing.assert_array_equal(sc.decode_sequence(encoded.data).frames, encoded.decoded)
    learned_against = [k for k, (flags, kinds) in enumerate(fuzz.layer_block_kinds(encoded.data))
                       if flags & sc._POSITIONS and not flags & sc._INTRA and kinds[-1] == int_blocks.LEARNED_RUNS]
    assert learned_against == [2, 4, 6, 7]
    relabelled = encoded.data[:4] + (18).to_bytes(2, "little") + encoded.data[6:]
    with pytest.raises(OwvError, match="unknown kind 34"):
        sc.decode_sequence(relabelled)
    monkeypatch.setattr(sc, "_count", lambda codes, ints, against=None: codes[0].add(ints))  # as in version 18
    unlearned = encoder.encode(frames, step)
    assert len(encoded.data) < len(unlearned.data)  # measured: 4,871 against 4,927 bytes


@pytest.mark.parametrize("weight", [0, 9])
def test_a_neighbour_weight_out_of_range_is_refused(sphere, encoder, weight):
    encoded = encoder.encode(wobble(sphere[0]), 3e-5)
    k = min(_neighbour_weights(encoded.data))

    def forge(kind, body):
        return (kind, body[:2] + bytes([weight]) + body[3:]) if kind == "FRAM" and body[1] == k else (kind, body)

    with pytest.raises(OwvError, match=f"layer {k} weighs its neighbours' ints by {weight} eighths"):
        sc.decode_sequence(_rebuilt(encoded.data, forge))


def test_report_counts_every_byte(sphere, encoder):
    frames = wobble(sphere[0])
    encoded, report = compress_sequence(encoder, frames, step=1e-3)
    assert report["bytes"] == len(encoded.data)
    assert report["bpvf"] == pytest.approx(8 * len(encoded.data) / (len(frames) * len(sphere[0])))
    assert report["mesh_bytes"] + report["handle_bytes"] + sum(layer["bytes"] for layer in report["layers"]) + 6 + 12 + len(
        sc._header_payload(encoded.header)) == len(encoded.data)


def test_kg_error_by_hand():
    A = np.zeros((2, 2, 3))
    A[0, 1, 0] = A[1, 1, 0] = 2.0  # each layer: points at x=0 and x=2, centroid x=1
    D = A.copy()
    D[1, 0, 0] = 0.5
    # ‖A − A'‖ = 0.5, ‖A − Ā‖ = sqrt(4 · 1) = 2
    assert sequence_errors(A, D)["kg_error"] == pytest.approx(25.0)


def test_bad_layers_are_refused(sphere):
    V = sphere[0]
    with pytest.raises(ValueError, match="vertices"):
        check_frames(np.zeros((3, len(V) + 1, 3)), len(V))
    frames = wobble(V, 3)
    frames[2, 5, 1] = np.nan
    with pytest.raises(ValueError, match="layer 2 has non-finite"):
        check_frames(frames, len(V))


def test_hole_fans_follow_every_layer():
    V, F = icosphere(2)
    open_F = F[3:]
    V_closed, F_closed = close_holes(V, open_F)
    E = fill_matrix(len(V), F_closed)
    moved = V * 1.7 + 0.2
    np.testing.assert_allclose(E @ moved, close_holes(moved, open_F)[0][len(V):])
    np.testing.assert_allclose(E @ V, V_closed[len(V):])


def test_hostile_streams_raise_owv_errors_only(sphere, encoder):
    data = encoder.encode(wobble(sphere[0], 3), 1e-3).data
    rng = np.random.default_rng(7)
    for trial in range(300):
        mutated = bytearray(data)
        if trial % 3 == 0:
            mutated = mutated[:rng.integers(0, len(data))]
        else:
            for _ in range(rng.integers(1, 4)):
                mutated[rng.integers(0, len(data))] = rng.integers(0, 256)
        try:
            sc.decode_sequence(bytes(mutated))
        except OwvError:
            pass


def test_a_forged_header_is_refused_before_allocating(sphere, encoder):
    from addon.core import owv_stream

    encoded = encoder.encode(wobble(sphere[0], 2), 1e-3)
    header = encoded.header
    header.vertices = 2 ** 31
    forged = owv_stream.header_bytes() + owv_stream.chunk("SEQH", sc._header_payload(header))
    with pytest.raises(OwvError, match="vertices"):
        sc.decode_sequence(forged)


jiggle = fuzz.jiggle  # the golden jiggle stream's layers, and the fuzz seed's


def test_jiggling_layers_send_their_ints_by_their_vertices_activity(sphere, encoder, monkeypatch):
    """Format 20: the layers after a group's first inter layer send their vertex ints in Rice
    codes by activity, the stream is shorter than without, and a version 19 decoder does not know them."""
    frames, step = jiggle(sphere[0]), 3e-4
    encoded = encoder.encode(frames, step, handle_fraction=0.0)
    np.testing.assert_array_equal(sc.decode_sequence(encoded.data).frames, encoded.decoded)
    by_activity = [k for k, (_, kinds) in enumerate(fuzz.layer_block_kinds(encoded.data)) if kinds[-1] == int_blocks.BY_ACTIVITY]
    assert by_activity == [2, 3, 4, 5]
    relabelled = encoded.data[:4] + (19).to_bytes(2, "little") + encoded.data[6:]
    with pytest.raises(OwvError, match="unknown kind 35"):
        sc.decode_sequence(relabelled)
    monkeypatch.setattr(int_blocks.Activity, "classes", lambda self, n: None)  # as in version 19
    plain = encoder.encode(frames, step, handle_fraction=0.0)
    assert len(encoded.data) < 0.97 * len(plain.data)  # measured: 5,733 against 6,005 bytes


def test_a_sparse_layer_drops_triples_worth_less_than_the_triple_gain():
    x = np.zeros((10, 3))
    x[0] = [0.7, 0.0, 0.0]  # coded: gains 0.49 − 0.09 = 0.4 step² < TRIPLE_GAIN
    x[1] = [0.7, 0.7, 0.0]  # gains 0.8
    x[2] = [0.0, -1.6, 0.0]  # rounds to −1 past the dead zone, gains 2.56 − 0.36
    np.testing.assert_array_equal(sc._vertex_ints(x)[:3], [[0, 0, 0], [1, 1, 0], [0, -1, 0]])
    dense = np.tile(x[:2], (5, 1))  # half the triples nonzero: not sparse, every coordinate dead-zoned alone
    np.testing.assert_array_equal(sc._vertex_ints(dense)[:2], [[1, 0, 0], [1, 1, 0]])
    rng = np.random.default_rng(19)
    y = rng.laplace(0, 0.3, (3000, 3))
    q = sc._vertex_ints(y)
    assert np.count_nonzero(q.any(axis=1)) < sc.SPARSE_SHARE * len(q)
    assert np.abs(y - q).max() <= sc.ERROR_BOUND and np.abs(y - q).max() > sc.DEAD_ZONE  # the bound is tight


def test_a_dense_layer_of_large_residuals_rounds_them_to_the_nearest_int():
    """Its magnitudes cost about the same bits each, so the threshold between two of them is
    within a few hundredths of a half step, where the dead zone's is 0.65."""
    x = np.random.default_rng(21).uniform(-20, 20, (1000, 3))
    q = sc._vertex_ints(x)
    inside = np.abs(x) < 19  # magnitude 20 is rare: a larger step up in bits
    assert np.mean(q == np.rint(x)) > 0.97 and np.mean(sc._dead_zone(x, sc.DEAD_ZONE) == np.rint(x)) < 0.9
    assert np.abs(x - q)[inside].max() < 0.55 and np.abs(x - q).max() <= sc.DEAD_ZONE


@pytest.mark.parametrize("scale, threshold", [
    (0.9, 0.594),  # 51 % of the ints 0, 33 % ±1: a ±1 costs log2(51 / 33) + 1 (its sign) = 1.63 bits more
    (0.45, 0.65),  # 76 % and 21 %: 2.86 bits more, and 0.5 + 2.86 · RATE_WEIGHT / 2 passes the dead zone
])
def test_rounding_by_rate_moves_the_zero_threshold_by_what_a_nonzero_int_costs(scale, threshold):
    x = np.random.default_rng(22).laplace(0, scale, (1000, 3))
    dead_zoned = sc._dead_zone(x, sc.DEAD_ZONE)
    q = sc._rounded_by_rate(x, dead_zoned)
    magnitude = np.abs(x)
    assert (q[magnitude < threshold - 0.01] == 0).all() and (q[(magnitude > threshold + 0.01) & (magnitude < 1)] != 0).all()
    assert np.abs(x - q).max() <= sc.DEAD_ZONE <= sc.ERROR_BOUND
    # a dense layer of such small ints keeps the dead zone: runs and triples price them
    assert np.count_nonzero(dead_zoned.any(axis=1)) >= sc.SPARSE_SHARE * len(x)
    np.testing.assert_array_equal(sc._vertex_ints(x), dead_zoned)


def test_learned_codes_restart_at_each_intra_layer(sphere, encoder):
    frames = wobble(sphere[0], layers=8)
    grouped = encoder.encode(frames, 3e-4, key_interval=4)
    np.testing.assert_array_equal(sc.decode_sequence(grouped.data).frames, grouped.decoded)
    learned = {}
    codes = sc._learned_codes(learned, False, 8)
    sc._count(codes, sparse_triples(30, 0.5, 20))
    assert sc._learned_codes(learned, False, 8) is codes and sc._learned_codes(learned, False, 10) is not codes
    assert codes[0].runs.sum() and not codes[1].runs.sum()  # ints sent as they are count in the first codes only
    assert sc._learned_codes(learned, True, 8) is None and not learned  # an intra layer: the group starts afresh


def bent_caps(V, F):
    """Five layers of a sphere whose caps the handle deformer bends sideways (units: 5), and
    the models that code layers 1–3: (frames, models)."""
    from addon.core.deform import HandleDeformer
    from addon.core.model_layers import DeformModel

    handles = np.concatenate([np.argsort(V[:, 2])[-15:], np.argsort(V[:, 2])[:15]])  # top and bottom caps
    targets = V[handles] + 0.3 * V[handles, 2:] ** 2 * [1.0, 0.0, 0.0]
    deformer = HandleDeformer(V, F, handles, targets, roi_radius=1.0, units=5, rotation_iterations=10)
    frames = np.stack([V] + [deformer.layer(k / 4)[0] for k in range(1, 5)])
    return frames, {k: DeformModel(0, k / 4, handles, targets, None, 1.0, 5, 10) for k in (1, 2, 3)}


@pytest.fixture(scope="module")
def handle_edit(sphere, encoder):
    """:func:`bent_caps` of the sphere, encoded: (frames, models, encoded)."""
    frames, models = bent_caps(*sphere[:2])
    return frames, models, encoder.encode(frames, 1e-5, models=models)


def _model_chunk(data, k):
    """The payload of layer ``k``'s MODL chunk."""
    return next(body for kind, body, _ in owv_stream.read_chunks(data)
                if kind == "MODL" and body[:4] == k.to_bytes(4, "little"))


def test_model_coded_layers_are_regenerated_by_the_decoder(handle_edit, encoder, monkeypatch):
    from addon.core import deform

    frames, models, encoded = handle_edit
    monkeypatch.setattr(deform, "fit_network", lambda *args, **kwargs: pytest.fail("the decoder trained a network"))
    decoded = sc.decode_sequence(encoded.data)  # the stream carries the encoder's network and start
    np.testing.assert_array_equal(decoded.frames, encoded.decoded)
    assert [layer.model for layer in encoded.layers] == [False, True, True, True, False]
    geometry = encoder.encode(frames, 1e-5)
    # 653 B (the handles, targets and network), then 29 B each; geometry-coded 1,361, 400 and 362 B
    assert sum(encoded.layers[k].bytes for k in (1, 2, 3)) < 0.5 * sum(geometry.layers[k].bytes for k in (1, 2, 3))
    # the operator's network and start, regenerated on the decoded rest layer: off by less than its step
    assert np.abs(decoded.frames[1:4] - frames[1:4]).max() < 1e-5
    with pytest.raises(ValueError, match="cannot be model-coded"):
        encoder.encode(frames, 1e-5, models={0: models[1]})


def test_rate_control_trains_each_deformation_once(handle_edit, sphere, monkeypatch):
    from addon.core import model_layers

    frames, models, _ = handle_edit
    calls = []
    trained = model_layers.trained
    monkeypatch.setattr(model_layers, "trained", lambda *args: calls.append(1) or trained(*args))
    encoder = sequence_encoder(*sphere, len(sphere[0]), size=33)  # its own: the fixture's has trained already
    encoded, report = compress_sequence(encoder, frames, psnr=70.0, models=models)
    assert len(calls) == 1 and report["psnr"] >= 70.0
    assert [layer["model_coded"] for layer in report["layers"]] == [False, True, True, True, False]


def test_a_model_layer_follows_its_rest_layer_smoothly(handle_edit, sphere):
    """What a decoder's numerics can move the rest layer by moves a model-coded layer by as
    little: its network is the stream's, not retrained (retraining on a rest moved by 1e-6
    kept 3 units on one numpy build and none on another, which moved the layer by 5e-4)."""
    from addon.core import model_layers

    _, _, encoded = handle_edit
    model = model_layers.read(_model_chunk(encoded.data, 1), 1, len(sphere[0]), {})
    moved = encoded.decoded[0] + np.random.default_rng(3).normal(scale=1e-6, size=encoded.decoded[0].shape)
    layer = model_layers.regenerate(model, moved, sphere[1], {})
    assert np.abs(layer - encoded.decoded[1]).max() < 1e-5


def test_a_version_8_stream_has_its_model_layers_trained_again_by_the_decoder(monkeypatch):
    from addon.core import deform, model_layers

    golden = (STREAMS / "bent_caps_33_v9.owv").read_bytes()  # :func:`bent_caps`; its FRAM chunks are version 8's
    sent = sc.decode_sequence(golden)
    model = model_layers.read(_model_chunk(golden, 1), 1, sent.header.vertices, {}, 9)
    v8 = _rebuilt(golden, lambda kind, body: (kind, model_layers.payload(1, model, version=8)
                                              if body == _model_chunk(golden, 1) else body))
    v8 = v8[:4] + (8).to_bytes(2, "little") + v8[6:]
    trainings = []
    fit = deform.fit_network
    monkeypatch.setattr(deform, "fit_network", lambda *args, **kwargs: trainings.append(1) or fit(*args, **kwargs))
    decoded = sc.decode_sequence(v8)
    assert len(trainings) == 1 and len(v8) < len(golden)  # one deformation, its network not sent
    # what version 8 decoders did: train and choose again on the decoded rest layer
    again = deform.HandleDeformer(decoded.frames[0], decoded.faces, model.handles, np.float32(model.targets),
                                  roi_radius=1.0, units=5, rotation_iterations=10)
    np.testing.assert_array_equal(decoded.frames[1:4], [again.layer(float(np.float32(k / 4)))[0] for k in (1, 2, 3)])
    np.testing.assert_array_equal(decoded.frames[[0, 4]], sent.frames[[0, 4]])


def test_a_model_layer_with_a_malformed_network_is_refused(handle_edit, sphere):
    from dataclasses import replace

    from addon.core import model_layers
    from addon.core.wavelet_network import WaveletNetwork

    _, models, encoded = handle_edit
    network = WaveletNetwork(["mexican_hat", "beta2"], np.full((2, 3), 0.5), np.array([0.25, 0.5]),
                             np.ones((2, 3)), np.eye(3), np.zeros(3), np.zeros(3), 1.0)
    model = replace(models[1], start="network", network=network)
    body = model_layers.payload(1, model)
    floats = len(body) - 4 * (16 + 7 * 2)  # where the f32 values start (after 2 family bytes)

    def edited(offset, value, fmt="<f"):
        changed = bytearray(body)
        changed[offset:offset + struct.calcsize(fmt)] = struct.pack(fmt, value)
        return bytes(changed)

    assert model_layers.read(body, 1, len(sphere[0]), {}).network.families == ["mexican_hat", "beta2"]
    for forged, reason in [(edited(floats - 4, 2, "<B"), "rotation start 2"),
                           (edited(floats - 3, 6, "<B"), "units, its settings 5"),
                           (edited(floats - 2, 6, "<B"), "unknown wavelet family"),
                           (edited(floats + 12, 0.0), "box extent 0"),
                           (edited(floats + 4 * (4 + 6), 20.0), "dilations outside"),
                           (edited(floats + 4 * (4 + 6 + 2), float("nan")), "non-finite values"),
                           (body + b"\0", "1 trailing bytes"), (body[:-1], "too short")]:
        with pytest.raises(OwvError, match=reason):
            model_layers.read(forged, 1, len(sphere[0]), {})
    # the largest weights and the smallest box a stream can send: the guide is absurd, the layer finite
    extreme = replace(network, W=np.full((2, 3), 3e38), A=np.full((3, 3), 3e38), scale=1e-45)
    decoded = sc.decode_sequence(_with_model_chunk(encoded.data, 1, replace(model, network=extreme)))
    assert np.isfinite(decoded.frames).all()


@pytest.fixture(scope="module")
def model_coded(sphere, encoder):
    """A rest layer and three layers model-coded as one handle edit of it: (frames, models, stream)."""
    from addon.core.model_layers import DeformModel

    V = sphere[0]
    handles = np.argsort(V[:, 2])[-6:]
    targets = V[handles] + [0.2, 0.0, 0.0]
    models = {k: DeformModel(0, k / 3, handles, targets, None, 1.0, 0, 4) for k in (1, 2, 3)}
    frames = np.stack([V] * 4)
    return frames, models, encoder.encode(frames, 1e-4, models=models).data


def _rebuilt(data, change):
    """``data`` with its chunks passed through ``change(kind, body) → (kind, body) or None``
    (CRCs made right)."""
    from addon.core import owv_stream

    chunks = [change(kind, body) for kind, body, _ in owv_stream.read_chunks(data)]
    return owv_stream.header_bytes() + b"".join(owv_stream.chunk(*c) for c in chunks if c is not None)


def _with_model_chunk(data, k, model):
    """``data`` with layer ``k``'s MODL chunk replaced by ``model``'s."""
    from addon.core import model_layers

    return _rebuilt(data, lambda kind, body: (kind, model_layers.payload(k, model) if kind == "MODL"
                                              and body[:4] == k.to_bytes(4, "little") else body))


def test_a_model_layer_beyond_the_operators_limits_is_refused(model_coded):
    from dataclasses import replace

    frames, models, data = model_coded
    sc.decode_sequence(_with_model_chunk(data, 1, models[1]))  # the rebuilt stream itself is fine
    for change in ({"units": 255, "start": "identity"}, {"rotation_iterations": 101}):
        with pytest.raises(OwvError, match="at most 100 and 100"):
            sc.decode_sequence(_with_model_chunk(data, 1, replace(models[1], **change)))


def test_model_layers_costing_more_than_the_budget_are_refused_before_any_solve(model_coded, encoder, monkeypatch):
    from addon.core import model_layers

    frames, models, data = model_coded
    n = frames.shape[1]
    assert n < model_layers.MIN_SOLVE_VERTICES  # so every solve counts as MIN_SOLVE_VERTICES vertices
    cost = model_layers.MIN_SOLVE_VERTICES * 3 * 5  # 3 layers of 4 + 1 solves; no network: no setup solves
    assert model_layers.work(n, models.values()) == cost
    monkeypatch.setattr(model_layers, "MAX_MODEL_WORK", cost - 1)
    monkeypatch.setattr(model_layers, "regenerate", lambda *args: pytest.fail("a solve ran"))
    with pytest.raises(OwvError, match="vertex solves"):
        sc.decode_sequence(data)
    with pytest.raises(ValueError, match="vertex solves"):
        encoder.encode(frames, 1e-4, models=models)


def test_many_model_layers_of_a_tiny_mesh_are_refused_for_their_fixed_cost_per_solve(monkeypatch):
    """Each solve costs ~1 ms whatever the mesh: 199 layers at 100 iterations on 12 vertices (a
    6 KB stream) took 33 s to decode when the budget counted 12 vertices a solve."""
    from dataclasses import replace

    from addon.core import model_layers
    from addon.core.model_layers import DeformModel

    V, F = icosphere(0)
    S = V / np.linalg.norm(V, axis=1, keepdims=True)
    tiny = sequence_encoder(V, F, S, len(V), size=33)
    handles = np.arange(4)
    models = {k: DeformModel(0, k / 199, handles, V[handles] * 1.1, None, 1.0, 0, 0) for k in range(1, 200)}
    data = tiny.encode(np.stack([V] * 200), 1e-4, models=models).data

    def heavier(kind, body):  # every model layer resealed at the operator's 100 rotation iterations
        if kind != "MODL":
            return kind, body
        k = int.from_bytes(body[:4], "little")
        return kind, model_layers.payload(k, replace(models[k], rotation_iterations=100))
    forged = _rebuilt(data, heavier)
    assert len(forged) < 20_000  # 19 KB
    monkeypatch.setattr(model_layers, "regenerate", lambda *args: pytest.fail("a solve ran"))
    with pytest.raises(OwvError, match="20,581,376 vertex solves"):  # 199 · 101 · 1024
        sc.decode_sequence(forged)


def test_compress_sequence_codes_geometry_when_the_models_cost_too_much(model_coded, encoder, monkeypatch):
    from addon.core import model_layers

    frames, models, _ = model_coded
    monkeypatch.setattr(model_layers, "MAX_MODEL_WORK", 1)
    encoded, report = compress_sequence(encoder, frames, step=1e-4, models=models)
    assert "vertex solves" in report["model_coding_skipped"]
    assert not any(layer["model_coded"] for layer in report["layers"])
    assert sc.decode_sequence(encoded.data).frames.shape == frames.shape


@pytest.fixture(scope="module")
def bending(sphere):
    """Poses that turn the sphere's top cap by angles that jump back and forth (a variational
    edit, as the cactus poses are): far from any linear combination of earlier poses."""
    from addon.core.laplacian_editing import LaplacianEditor

    V, F = sphere[0], sphere[1]
    top, bottom = np.argsort(V[:, 2])[-20:], np.argsort(V[:, 2])[:20]
    editor = LaplacianEditor(V, F, np.concatenate([top, bottom]))
    frames = [V]
    for angle in (0.8, -0.5, 1.1, -0.9, 0.3):
        c, s = np.cos(angle), np.sin(angle)
        turned = (V[top] - [0, 0, 0.5]) @ np.array([[1, 0, 0], [0, c, -s], [0, s, c]]).T + [0, 0, 0.5]
        frames.append(editor.solve(np.concatenate([turned, V[bottom]]), iterations=5))
    return np.stack(frames)


def test_bending_poses_are_predicted_from_handles(bending, encoder, monkeypatch):
    from addon.core import owv_stream

    monkeypatch.setattr(sc, "HANDLE_KINDS", ("edited",))
    step = 1e-3
    with_handles = encoder.encode(bending, step)
    linear_only = encoder.encode(bending, step, handle_fraction=0.0)
    assert any(layer.handle_predicted for layer in with_handles.layers)
    assert not any(layer.handle_predicted for layer in linear_only.layers)
    for mine, linear in zip(with_handles.layers, linear_only.layers):  # 1,157 vs 1,864 B and 984 vs 1,336 B here
        assert mine.bytes < (0.8 if mine.handle_predicted else 1.1) * linear.bytes
    assert len(with_handles.data) < len(linear_only.data)
    assert [kind for kind, _, _ in owv_stream.read_chunks(with_handles.data)][:3] == ["SEQH", "MESH", "HNDL"]
    assert with_handles.handle_bytes > 0 and linear_only.handle_bytes == 0
    decoded = sc.decode_sequence(with_handles.data).frames
    np.testing.assert_array_equal(decoded, with_handles.decoded)
    assert np.abs(decoded - bending).max() <= sc.ERROR_BOUND * step + 1e-12
    for layer in with_handles.layers:  # every prefix ending at a layer still decodes
        assert len(sc.decode_sequence(with_handles.data[:layer.end]).frames) == layer.index + 1


def test_a_group_starts_handle_prediction_once_its_trials_pay_for_the_decoders_factorization(bending, encoder,
                                                                                           monkeypatch):
    monkeypatch.setattr(sc, "HANDLE_KINDS", ("edited",))  # interpolation pays no price
    step, n = 1e-3, bending.shape[1]
    linear, _ = encoder._encode(bending, step, handle_fraction=0.0)  # the layers' own choices of image layers
    monkeypatch.setattr(sc, "HANDLE_GROUP_BYTES_PER_VERTEX", 0.0)
    free, _ = encoder._encode(bending, step)
    first = next(layer.index for layer in free.layers if layer.handle_predicted)
    saved = linear.layers[first].bytes - free.layers[first].bytes  # 673 bytes, then 536 by the next trial
    assert saved > 0
    monkeypatch.setattr(sc, "HANDLE_GROUP_BYTES_PER_VERTEX", (saved - 0.5) / n)
    assert encoder._encode(bending, step)[0].layers[first].handle_predicted
    monkeypatch.setattr(sc, "HANDLE_GROUP_BYTES_PER_VERTEX", (saved + 0.5) / n)
    layers = encoder._encode(bending, step)[0].layers
    assert not layers[first].handle_predicted and layers[first].bytes == linear.layers[first].bytes
    assert layers[first + 1].handle_predicted  # the two trials' savings together pay
    monkeypatch.setattr(sc, "HANDLE_GROUP_BYTES_PER_VERTEX", 1e9)
    assert encoder._encode(bending, step)[0].data == linear.data


def test_a_group_stops_trying_handles_after_losing_in_a_row(sphere, encoder, monkeypatch):
    """Layers of independent noise: no edit of the rest layer predicts them, so each trial loses;
    after HANDLE_PATIENCE of them the group's later layers are not tried (every group anew)."""
    V = sphere[0]
    noise = np.random.default_rng(3).normal(scale=0.01, size=(9, *V.shape))
    frames = V + noise
    trials = []
    tried = sc.SequenceEncoder._code_with_handles
    monkeypatch.setattr(sc.SequenceEncoder, "_code_with_handles",
                        lambda self, k, *args: trials.append(k) or tried(self, k, *args))
    encoded = encoder.encode(frames, 1e-3, image_ratios=())  # one pass
    assert trials == [1, 2, 3] and not any(layer.handle_predicted for layer in encoded.layers)
    trials.clear()
    encoder.encode(frames, 1e-3, key_interval=5, image_ratios=())
    assert trials == [1, 2, 3, 6, 7, 8]
    trials.clear()
    monkeypatch.setattr(sc, "HANDLE_PATIENCE", 100)
    assert encoder.encode(frames, 1e-3, image_ratios=()).data == encoded.data  # patience saved only lost trials
    assert trials == list(range(1, 9))


def test_forged_handle_streams_are_refused(bending, encoder, monkeypatch):
    from addon.core import model_layers

    monkeypatch.setattr(sc, "HANDLE_KINDS", ("edited",))
    data = encoder.encode(bending, 1e-3).data
    assert sc.decode_sequence(_rebuilt(data, lambda kind, body: (kind, body))).frames.shape == bending.shape
    with pytest.raises(OwvError, match="no HNDL chunk"):
        sc.decode_sequence(_rebuilt(data, lambda kind, body: None if kind == "HNDL" else (kind, body)))
    outside = sh.pack_handle_set(np.array([0, 5, len(bending[0])]))
    with pytest.raises(OwvError, match="out of range"):
        sc.decode_sequence(_rebuilt(data, lambda kind, body: (kind, outside if kind == "HNDL" else body)))

    def fine_inter_layer(kind, body):
        if kind == "FRAM" and body[1] == 1:
            return kind, bytes([body[0] | 8]) + body[1:]
        return kind, body
    with pytest.raises(OwvError, match="flags"):
        sc.decode_sequence(_rebuilt(data, fine_inter_layer))
    monkeypatch.setattr(model_layers, "MAX_MODEL_WORK", 1)
    monkeypatch.setattr(sh.HandlePredictor, "predict", lambda *args: pytest.fail("a solve ran"))
    with pytest.raises(OwvError, match="vertex solves"):
        sc.decode_sequence(data)
    assert not any(layer.handle_predicted for layer in encoder.encode(bending, 1e-3).layers)


def test_smoothed_predictions_decode_exactly_and_cost_less_than_raw_ones(sphere, encoder):
    frames = wobble(sphere[0], layers=10)
    raw = encoder.encode(frames, 1e-3, smoothing=0)
    smoothed = encoder.encode(frames, 1e-3)
    assert sum(bool(f & sc._SMOOTHED) for f in _flags(smoothed.data)) >= 3
    assert not any(f & sc._SMOOTHED for f in _flags(raw.data))
    assert len(smoothed.data) < 0.97 * len(raw.data)
    decoded = sc.decode_sequence(smoothed.data)
    assert decoded.header.smoothing == sc.SMOOTHING
    np.testing.assert_array_equal(decoded.frames, smoothed.decoded)


def _frame_payloads(data):
    from addon.core import owv_stream

    return [body for kind, body, _ in owv_stream.read_chunks(data) if kind == "FRAM"]


def _flags(data):
    return [sc._frame_flags(payload) for payload in _frame_payloads(data)]


def test_a_smoothed_layer_in_a_stream_without_smoothing_is_refused(sphere, encoder):
    data = encoder.encode(wobble(sphere[0], layers=4), 1e-3, smoothing=0).data
    flagged = _rebuilt(data, lambda kind, body: (kind, bytes([body[0] | sc._SMOOTHED]) + body[1:])
                       if kind == "FRAM" and not body[0] & sc._INTRA else (kind, body))
    with pytest.raises(OwvError, match="flags"):
        sc.decode_sequence(flagged)
    with pytest.raises(ValueError, match="smoothing must be between 0 and 64"):
        encoder.encode(wobble(sphere[0], layers=2), 1e-3, smoothing=65)


def test_estimated_bits_is_each_blocks_empirical_entropy():
    assert sc._estimated_bits([0, 0, 1, 1], block=4) == 4.0  # 4 values × 1 bit
    assert sc._estimated_bits([5, 5, 5, 5, -3, 2, -3, 2], block=4) == 4.0  # a constant block costs nothing
    assert sc._estimated_bits([7, 7, 7], block=2) == 0.0 and sc._estimated_bits([]) == 0.0
    values = np.random.default_rng(6).integers(-40, 40, size=10_000)
    blocks = [values[i:i + 4096] for i in range(0, len(values), 4096)]
    expected = sum(-np.sum(c * np.log2(c / len(b))) for b in blocks for c in [np.unique(b, return_counts=True)[1]])
    assert np.isclose(sc._estimated_bits(values), expected, rtol=1e-12)


@pytest.mark.parametrize("threads", ["1", "2"])
def test_each_groups_editor_is_factorized_once_ahead_of_its_trials(bending, encoder, monkeypatch, threads):
    """The editor of a group is built when its intra layer is coded (on a worker thread when there
    are two), once per group, and the stream is the same bytes either way."""
    frames = np.concatenate([bending, 1.01 * bending])  # group 6's rest layer another one's
    monkeypatch.setenv("OCTAWAVE_THREADS", threads)
    events, built = [], []
    editor, start, trial = sh.LaplacianEditor, sh.in_background, sc.SequenceEncoder._code_with_handles
    monkeypatch.setattr(sh, "LaplacianEditor", lambda V, *args: built.append(V[0].copy()) or editor(V, *args))
    monkeypatch.setattr(sh, "in_background", lambda *call: events.append("factorize") or start(*call))
    monkeypatch.setattr(sc.SequenceEncoder, "_code_with_handles",
                        lambda self, k, *args: events.append(k) or trial(self, k, *args))
    encoded = encoder.encode(frames, 1e-3, key_interval=6, image_ratios=())
    assert events[0] == "factorize" and events.index("factorize", 1) < events.index(7)
    assert events.count("factorize") == len(built) == 2  # groups 0 and 6, once each
    np.testing.assert_array_equal(built, encoded.decoded[[0, 6], 0])  # each group's decoded rest layer
    assert sum(layer.handle_predicted for layer in encoded.layers) >= 2
    monkeypatch.setenv("OCTAWAVE_THREADS", "2" if threads == "1" else "1")
    assert encoder.encode(frames, 1e-3, key_interval=6, image_ratios=()).data == encoded.data


def test_a_stream_with_both_kinds_of_handle_layers_lists_each_kinds_handles(bending, encoder):
    encoded = encoder.encode(bending, 1e-3)
    assert {layer.interpolated for layer in encoded.layers if layer.handle_predicted} == {False, True}
    handles = sh.handle_sets(bending, sh.HANDLE_FRACTION)
    edited = sh.pack_handle_set(handles["edited"])
    hndl = next(body for kind, body, _ in owv_stream.read_chunks(encoded.data) if kind == "HNDL")
    assert hndl == edited + sh.pack_handle_set(handles["interpolated"])
    np.testing.assert_array_equal(sc.decode_sequence(encoded.data).frames, encoded.decoded)
    n = len(bending[0])
    for forged, reason in ((hndl + b"\0", "has 1 trailing bytes"), (edited + b"\5" * 2, "too short"),
                           (edited + sh.pack_handle_set(np.array([], dtype=np.int64)), "lists 0 handles"),
                           (edited + sh.pack_handle_set(np.array([0, 5, n])), "out of range"),
                           (edited + varint.encode([n + 1, 0]), f"lists {n + 1} vertices"),
                           (edited + sh.pack_handle_set(np.array([2 ** 40])), "out of range")):
        with pytest.raises(OwvError, match=reason):
            sc.decode_sequence(_rebuilt(encoded.data, lambda kind, body: (kind, forged if kind == "HNDL" else body)))


@pytest.mark.parametrize("threads", ["1", "2"])
def test_a_rest_layer_the_editor_refuses_is_coded_without_handles(bending, encoder, monkeypatch, threads):
    monkeypatch.setenv("OCTAWAVE_THREADS", threads)

    def refuse(*args):
        raise ValueError("the rest mesh has collapsed (zero-area) triangles")

    monkeypatch.setattr(sh, "LaplacianEditor", refuse)
    encoded = encoder.encode(bending, 1e-3)
    assert all(layer.interpolated for layer in encoded.layers if layer.handle_predicted)  # no layer edited
    monkeypatch.setattr(sc, "HANDLE_KINDS", ("edited",))
    encoded = encoder.encode(bending, 1e-3)
    assert not any(layer.handle_predicted for layer in encoded.layers)
    assert encoded.data == encoder.encode(bending, 1e-3, handle_fraction=0.0).data


def test_an_elastic_motion_interpolates_its_handle_offsets(sphere, encoder, monkeypatch):
    """The wobble is no edit of the rest pose, but what its linear prediction misses is smooth:
    its layers take the interpolated offsets, which a decoder applies without a factorization.
    (Sending the ints against their neighbours' takes up much of that smooth part too, so it is
    left out here: with it, edited offsets alone give the shorter stream, 4,203 against 4,214 bytes.)"""
    monkeypatch.setattr(sc, "NEIGHBOUR_WEIGHTS", ())
    frames = wobble(sphere[0], layers=5)
    encoded = encoder.encode(frames, 3e-4, handle_fraction=0.1)
    interpolated = [layer.index for layer in encoded.layers if layer.interpolated]
    assert interpolated and all(encoded.layers[k].handle_predicted for k in interpolated)
    flags = [body[0] for kind, body, _ in owv_stream.read_chunks(encoded.data) if kind == "FRAM"]
    assert all(flags[k] & 64 and flags[k] & 4 for k in interpolated)
    monkeypatch.setattr(sc, "HANDLE_KINDS", ("edited",))
    assert len(encoded.data) < len(encoder.encode(frames, 3e-4, handle_fraction=0.1).data)
    monkeypatch.setattr(sc, "HANDLE_KINDS", ("interpolated",))
    interpolated_only = encoder.encode(frames, 3e-4, handle_fraction=0.1)
    assert sum(layer.interpolated for layer in interpolated_only.layers) >= len(interpolated)
    monkeypatch.setattr(sh, "LaplacianEditor", lambda *args: pytest.fail("an interpolated layer factorized"))
    np.testing.assert_array_equal(sc.decode_sequence(interpolated_only.data).frames, interpolated_only.decoded)
    assert np.abs(interpolated_only.decoded - frames).max() <= sc.ERROR_BOUND * 3e-4 + 1e-12


def test_forged_interpolated_layers_are_refused(sphere, encoder, monkeypatch):
    from addon.core import handle_interpolation

    frames = wobble(sphere[0], layers=5)
    data = encoder.encode(frames, 3e-4, handle_fraction=0.1).data
    k = next(k for k, (kind, body, _) in enumerate(owv_stream.read_chunks(data)[3:]) if body[0] & 64)

    def without_handles_flag(kind, body):
        if kind == "FRAM" and body[1] == k:
            return kind, bytes([body[0] & ~4]) + body[1:]
        return kind, body
    with pytest.raises(OwvError, match="flags"):  # 64 goes only with 4
        sc.decode_sequence(_rebuilt(data, without_handles_flag))
    monkeypatch.setattr(handle_interpolation, "MAX_WORK", len(sphere[0]))
    with pytest.raises(OwvError, match="passes the limits"):
        sc.decode_sequence(data)
    assert not any(layer.interpolated for layer in encoder.encode(frames, 3e-4, handle_fraction=0.1).layers)


def test_rate_control_finds_the_handles_once_per_share(sphere, encoder, monkeypatch):
    calls = []
    real = sc.handle_sets
    monkeypatch.setattr(sc, "handle_sets", lambda frames, fraction: calls.append(fraction) or real(frames, fraction))
    frames = wobble(sphere[0])
    first = compress_sequence(encoder, frames, psnr=60.0)[0]
    assert sorted(calls) == sorted(set(calls))  # every try at a share after its first reuses its handles
    assert compress_sequence(encoder, frames, psnr=60.0)[0].data == first.data and len(calls) == len(set(calls))
    encoder.encode(frames[::-1].copy(), 3e-4)  # other frames: found afresh
    assert len(calls) == len(set(calls)) + 1
