"""The sequence codec's handles: where they go, the ladder of shares rate control climbs, and the
editor factorizations an encode's passes share."""

import numpy as np
import pytest

from addon.core import rate_control
from addon.core import sequence_handles as sh
from tests.core.test_sequence_codec import sphere  # noqa: F401 (a fixture)


def test_an_encodes_two_passes_share_the_handle_editors_factorization(sphere):
    V, F = sphere[0], sphere[1]
    editors = {}
    handles = sh.handle_sets(V[None], 0.05)
    first, second = sh.HandlePredictor(handles, F, editors), sh.HandlePredictor(handles, F, editors)
    first.prepare(0, V)
    second.prepare(0, V.copy())
    assert second.editor is first.editor and len(editors) == 1
    moved = V * 1.01
    second.prepare(0, moved)
    second.prepare(3, moved * 1.01)  # the previous one stays (the other pass may ask for it); older ones go
    assert len(editors) == 2 and first.editor not in editors.values() and second.editor in editors.values()


def test_without_motion_past_an_affine_map_both_kinds_of_handles_spread_evenly(sphere):
    V = sphere[0]
    even = sh.choose_handles(V, 0.05)
    assert len(even) == round(0.05 * len(V)) and np.array_equal(even, np.sort(even))
    A = np.array([[1.2, 0.1, 0.0], [-0.2, 0.9, 0.3], [0.0, 0.1, 1.1]])
    for frames in (V[None], np.stack([V, V]), np.stack([V, V @ A.T + [0.3, -1.0, 2.0], 2 * V])):
        handles = sh.handle_sets(frames, 0.05)
        np.testing.assert_array_equal(handles["edited"], even)
        np.testing.assert_array_equal(handles["interpolated"], even)
    assert sh.handle_sets(V[None], 0.0) is None and sh.handle_sets(V[:40][None], 0.05) is None  # 16 handles > 40 / 4


def test_interpolated_layers_handles_go_where_the_motion_is(sphere):
    """A cap that jiggles on a still sphere: the edited layers' handles stay spread evenly, the
    interpolated ones' gather on the cap."""
    V = sphere[0]
    cap = V[:, 2] > 0.7  # 16 % of the vertices
    rng = np.random.default_rng(1)
    jiggle = cap[:, None] * (V[:, 2:] - 0.7)  # fading in from the cap's rim
    frames = np.stack([V] + [V + 0.05 * jiggle * np.sin(3 * V + rng.normal(size=3)) for _ in range(6)])
    handles = sh.handle_sets(frames, 0.05)
    np.testing.assert_array_equal(handles["edited"], sh.choose_handles(V, 0.05))
    assert cap[handles["edited"]].mean() < 0.2 and cap[handles["interpolated"]].mean() > 0.5  # 5 and 20 of 32


def test_handle_ladder_doubles_from_one_percent_up_to_the_most():
    assert sh.handle_ladder(0.08) == (0.01, 0.02, 0.04, 0.08) == rate_control.HANDLE_FRACTIONS
    assert sh.handle_ladder(0.03) == (0.01, 0.02, 0.03)
    assert sh.handle_ladder(0.01) == (0.01,) and sh.handle_ladder(0.005) == (0.005,)
    assert sh.handle_ladder(0.0) == (0.0,)
    with pytest.raises(ValueError, match="between 0 and 0.25"):
        sh.handle_ladder(0.3)
