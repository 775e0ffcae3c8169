"""GIFs of long roads stay readable: an ego-following window (default) instead of the whole road,
the adversary drawn in a colour no lane marking has, captions that say what is shown."""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.colors import to_rgb
from PIL import Image

from alignadv.errors import ScenarioValidationError
from alignadv.scenario import render_style as st
from alignadv.scenario.render import _title, render_gif, render_scenario
from alignadv.scenario.render_view import DEFAULT_FOLLOW_M, LOOK_AHEAD, check_view, follow_views
from alignadv.scenario.types import AgentType
from tests.unit.scenario.builders import AgentSpec, make_scenario


def _near(image: Image.Image, colour: str, tol: int = 10) -> int:
    rgb = np.asarray(image.convert("RGB")).astype(int)
    want = np.array([round(c * 255) for c in to_rgb(colour)])
    return int((np.abs(rgb - want).max(axis=-1) <= tol).sum())


@pytest.fixture(scope="module")
def long_road():  # type: ignore[no-untyped-def]
    """The SDC drives ~250 m in 9 s (28 m/s) behind a car of the same speed: a 'full' view must show it all."""
    return make_scenario([AgentSpec(AgentType.VEHICLE, (20.0, 0.0), (28.0, 0.0))], sdc_speed=28.0)


def test_follow_windows_sit_ahead_of_the_sdc() -> None:
    pos = np.stack([np.arange(5) * 10.0, np.zeros(5)], axis=1)
    valid = np.array([False, True, True, False, True])
    views = follow_views(pos, np.zeros(5), valid, size_m=40.0)
    assert [v.half for v in views] == [20.0] * 5
    assert [v.cx for v in views] == [10.0 + 10, 10.0 + 10, 20.0 + 10, 20.0 + 10, 40.0 + 10]  # invalid: nearest valid
    assert LOOK_AHEAD * 40.0 == 10.0
    with pytest.raises(ScenarioValidationError, match="never valid"):
        follow_views(pos, np.zeros(5), np.zeros(5, bool))


@pytest.mark.parametrize(("view", "size", "message"), [("zoom", 80.0, "unknown view 'zoom'"), ("follow", 2.0, "[10.0")])
def test_bad_views_are_refused(view: str, size: float, message: str) -> None:
    with pytest.raises(ScenarioValidationError, match=message.replace("[", r"\[")):
        check_view(view, size)


def test_the_follow_view_draws_cars_several_times_larger(long_road, tmp_path) -> None:  # type: ignore[no-untyped-def]
    follow = Image.open(render_gif(long_road, tmp_path / "f.gif", every=30))
    full = Image.open(render_gif(long_road, tmp_path / "w.gif", every=30, view="full"))
    assert follow.n_frames == full.n_frames == 4 and follow.size == full.size == (540, 540)
    follow.seek(2)
    full.seek(2)
    sdc_follow, sdc_full = _near(follow, st.SDC_COLOR), _near(full, st.SDC_COLOR)
    # the 5.3 m SDC box (and its trail): ~30 px long in an 80 m window, a few px in a 270 m one
    assert sdc_follow > 4 * sdc_full > 0


def test_a_still_can_follow_too_and_sizes_are_metres(long_road, tmp_path) -> None:  # type: ignore[no-untyped-def]
    small = Image.open(render_scenario(long_road, tmp_path / "s.png", view="follow", size_m=40.0))
    large = Image.open(render_scenario(long_road, tmp_path / "l.png", view="follow", size_m=160.0))
    assert _near(small, st.SDC_COLOR) > 3 * _near(large, st.SDC_COLOR) > 0
    assert DEFAULT_FOLLOW_M == 80.0


def test_the_adversary_colour_is_no_lane_marking_colour() -> None:
    markings = [st.WHITE, st.YELLOW, st.LANE_CENTRE, st.ROAD_EDGE, *(c for c, _, _ in st.ROAD_LINE_STYLE.values())]
    cand = np.array(to_rgb(st.CANDIDATE_COLOR))
    assert min(np.abs(cand - np.array(to_rgb(c))).max() for c in markings) > 0.35  # not yellow/orange any more
    assert st.CANDIDATE_COLOR in st.KEY_COLORS  # kept exactly in GIF palettes


def test_titles_name_the_adversary_or_say_why_there_is_none(long_road) -> None:  # type: ignore[no-untyped-def]
    assert _title(long_road, 1)[1] == "adversary candidate a1 (closest to the SDC path)"
    assert "no adversary candidate (no other vehicle valid" in _title(long_road, None)[1]
    caption = "rule expert rollout · candidate 0 (the logged future) · adversary a1 · verdict: solvable (RC 0.97)"
    lines = _title(long_road, 1, caption)
    assert lines[0].startswith("straight-0") and " ".join(lines[1:]) == caption and len(lines) == 3  # wrapped
