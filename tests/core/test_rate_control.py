"""Rate control: the step searches, and the handle shares and step schedules they climb, on
real encodes of the wobbled sphere and on stand-in encoders whose psnr and bytes are known."""

from types import SimpleNamespace

import numpy as np
import pytest

from addon.core import rate_control as rc
from addon.core import sequence_codec as sc
from addon.core.metrics import bbox_diagonal, sequence_errors
from addon.core.sequence import compress_sequence
from tests.core.test_sequence_codec import encoder, sphere, wobble  # noqa: F401 (fixtures)


def test_rate_control_reaches_the_psnr_and_keeps_within_the_rate(sphere, encoder, monkeypatch):
    """At a psnr target the stream kept is the smallest of every try that reached it, over all
    the handle shares and schedules searched, and a coarser step would not have done."""
    frames, tries = wobble(sphere[0]), []
    encode = encoder.encode

    def recorded(frames, step, **options):
        encoded = encode(frames, step, **options)
        tries.append((len(encoded.data), sequence_errors(frames, encoded.decoded)["psnr"]))
        return encoded

    monkeypatch.setattr(encoder, "encode", recorded)
    encoded, report = compress_sequence(encoder, frames, psnr=65.0)
    monkeypatch.undo()
    assert report["psnr"] >= 65.0 and len(tries) > 10
    assert report["bytes"] == min(size for size, psnr in tries if psnr >= 65.0)
    coarser = encoder.encode(frames, encoded.header.step * 1.3)
    assert sequence_errors(frames, coarser.decoded)["psnr"] < 65.0 or len(coarser.data) >= len(encoded.data)
    encoded, report = compress_sequence(encoder, frames, bpvf=12.0)
    assert report["bpvf"] <= 12.0
    assert 8 * len(encoder.encode(frames, encoded.header.step / 1.3).data) / (8 * len(sphere[0])) > 12.0 * 0.98
    with pytest.raises(ValueError, match="out of reach"):
        compress_sequence(encoder, frames, bpvf=0.01)


def test_rate_control_keeps_a_step_schedule_only_where_it_saves_bytes(sphere, encoder):
    frames = wobble(sphere[0])
    default = rc.encode_for_target(encoder, frames, psnr=60.0, step_schedules=sc.STEP_SCHEDULES[:1])
    encoded, report = compress_sequence(encoder, frames, psnr=60.0)
    assert tuple(report["step_schedule"]) in sc.STEP_SCHEDULES and report["psnr"] >= 60.0
    assert len(encoded.data) <= len(default.data)
    assert (len(encoded.data) < len(default.data)) == (tuple(report["step_schedule"]) != sc.STEP_SCHEDULES[0])


@pytest.mark.parametrize("shape", ["affine", "jump"])
def test_rate_control_search_by_false_position(sphere, monkeypatch, shape):
    """The step search on a psnr that is affine in the log step (as real ones nearly are) and on
    one that jumps: each returns a step that reaches the target, next to the crossing, the
    affine one in a few tries, the jump within the bisection's tries."""
    frames = sphere[0][None]
    crossing = 1.7 * sc.step_for_psnr(bbox_diagonal(frames[0]), 60.0)

    def psnr_at(step):
        if shape == "affine":
            return 60.0 - 20.0 * np.log10(step / crossing)
        return 61.0 if step <= crossing else 59.0

    tries = []

    class Encoder:
        def encode(self, frames, step, **options):
            tries.append(step)
            return SimpleNamespace(decoded=psnr_at(step), data=b"", step=step, dropped_images=False)

    monkeypatch.setattr(rc, "sequence_errors", lambda frames, decoded: {"psnr": decoded})
    found = rc.encode_for_target(Encoder(), frames, psnr=60.0, handle_fractions=(0.01,),
                                 step_schedules=sc.STEP_SCHEDULES[:1]).step
    assert found <= crossing * (1 + 1e-12) and psnr_at(found) >= 60.0
    if shape == "affine":
        assert len(tries) <= 5 and psnr_at(found) <= 60.01
    else:  # the Illinois weights make some tries off-centre: within twice the bisection's bracket
        assert len(tries) <= 2 + 10 and crossing / found <= 4.0 ** (2.0 ** -9)


def test_rate_control_keeps_the_smallest_stream_of_the_tries_that_reach_the_target(sphere, monkeypatch):
    """Bytes are not quite monotone in the step: where a finer step happens to give fewer bytes,
    the search keeps that try, not the last one to reach the target."""
    frames = sphere[0][None]
    crossing = 1.7 * sc.step_for_psnr(bbox_diagonal(frames[0]), 60.0)
    tries = []

    class Encoder:
        def encode(self, frames, step, **options):
            psnr = 60.0 - 20.0 * np.log10(step / crossing)
            encoded = SimpleNamespace(decoded=psnr, data=bytes(int(100_000 - 1000 * psnr)), step=step,
                                      dropped_images=False)  # finer steps, fewer bytes
            tries.append(encoded)
            return encoded

    monkeypatch.setattr(rc, "sequence_errors", lambda frames, decoded: {"psnr": decoded})
    found = rc.encode_for_target(Encoder(), frames, psnr=60.0, handle_fractions=(0.01,),
                                 step_schedules=sc.STEP_SCHEDULES[:1])
    reaching = [t for t in tries if t.decoded >= 60.0]
    assert len(reaching) >= 2 and found is min(reaching, key=lambda t: len(t.data))
    assert found is not reaching[-1]  # the last try to reach the target has more bytes


def test_rate_control_picks_the_handle_share_with_the_fewest_bytes_at_the_target(sphere, monkeypatch):
    """More handles raise the psnr at a given step, so shares must be compared where each
    reaches the target: here 4 % is cheapest there (1 % is cheapest at any one step), and
    the climb stops at 8 %, which costs more."""
    frames = sphere[0][None]
    crossing = sc.step_for_psnr(bbox_diagonal(frames[0]), 60.0)
    extra = {0.01: 500, 0.02: 200, 0.04: 0, 0.08: 300}
    tries = []

    class Encoder:
        def encode(self, frames, step, handle_fraction=None, **options):
            tries.append(handle_fraction)
            gain = 3.0 * np.log2(handle_fraction / 0.01) if handle_fraction else 0.0
            psnr = 60.0 - 20.0 * np.log10(step / crossing) + gain
            return SimpleNamespace(decoded=psnr, data=bytes(int(1000 * psnr) + extra.get(handle_fraction, 0)),
                                   fraction=handle_fraction, dropped_images=False)

    monkeypatch.setattr(rc, "sequence_errors", lambda frames, decoded: {"psnr": decoded})
    found = rc.encode_for_target(Encoder(), frames, psnr=60.0, handle_fractions=(0.01, 0.02, 0.04, 0.08))
    assert found.fraction == 0.04 and 60.0 <= found.decoded <= 60.01
    assert sorted(set(tries)) == [0.01, 0.02, 0.04, 0.08] and tries.index(0.02) > tries.index(0.01)
    within_rate = rc.encode_for_target(Encoder(), frames, bpvf=8 * 60_000 / len(frames[0]),
                                       handle_fractions=(0.01, 0.02, 0.04, 0.08))
    assert within_rate.fraction == 0.04 and len(within_rate.data) <= 60_000  # the highest psnr at that rate
    tries.clear()  # intra layers take no handles: one search
    assert rc.encode_for_target(Encoder(), frames, psnr=60.0, mode="intra").fraction == 0.0
    assert set(tries) == {0.0}


def test_rate_control_tries_every_schedule_from_the_same_start(sphere, encoder, monkeypatch):
    frames, tried, starts = wobble(sphere[0]), [], {}
    real = encoder.encode

    def encode(frames, step, schedule=sc.STEP_SCHEDULES[0], **options):
        tried.append(schedule)
        starts.setdefault(schedule, step)
        return real(frames, step, schedule=schedule, **options)

    monkeypatch.setattr(encoder, "encode", encode)
    # (64, 64, 64) is the plain schedule at 8 × the step: never better, yet (16, 10, 6) is still tried
    rc.encode_for_target(encoder, frames, psnr=60.0, handle_fractions=(0.01,),
                         step_schedules=((8, 8, 8), (64, 64, 64), (16, 10, 6)))
    assert {(64, 64, 64), (16, 10, 6)} <= set(tried)
    assert starts[64, 64, 64] == starts[16, 10, 6]  # both from the step the plain schedule's search found
