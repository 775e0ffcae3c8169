"""Rendering: PNG and GIF files are written, look as specified, and leave no global state."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from matplotlib.colors import to_rgb
from PIL import Image

from alignadv.errors import ScenarioValidationError
from alignadv.scenario import render_style as st
from alignadv.scenario.render import compute_view, render_gif, render_scenario
from alignadv.scenario.render_agents import box_corners, short_id
from alignadv.scenario.render_map import visible
from alignadv.scenario.types import AgentType, Polylines
from tests.unit.scenario.builders import AgentSpec, make_scenario


def _pixels_near(image: Image.Image, colour: str, tol: int = 12) -> int:
    """Number of pixels within `tol` (per channel, 0-255) of `colour`."""
    rgb = np.asarray(image.convert("RGB")).astype(int)
    want = np.array([round(c * 255) for c in to_rgb(colour)])
    return int((np.abs(rgb - want).max(axis=-1) <= tol).sum())


@pytest.fixture
def scenario():  # type: ignore[no-untyped-def]
    agents = [
        AgentSpec(AgentType.VEHICLE, (25.0, 0.0), (9.0, 0.0)),
        AgentSpec(AgentType.VEHICLE, (10.0, 3.5), (10.0, 0.0)),
        AgentSpec(AgentType.PEDESTRIAN, (62.0, -6.0), (0.0, 1.2)),
        AgentSpec(AgentType.CYCLIST, (40.0, 4.5), (4.0, 0.0)),
        AgentSpec(AgentType.OTHER, (30.0, -4.8), (0.0, 0.0)),
    ]
    return make_scenario(agents)


# --------------------------------------------------------------------------------------------
# PNG


def test_png_is_written_with_candidate_and_sdc_colours(scenario, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    path = render_scenario(scenario, tmp_path / "sub" / "s.png")
    assert path == tmp_path / "sub" / "s.png" and path.stat().st_size > 10_000
    image = Image.open(path)
    assert image.format == "PNG" and image.size == (880, 880)
    assert _pixels_near(image, st.SDC_COLOR) > 50
    assert _pixels_near(image, st.CANDIDATE_COLOR) > 50
    assert _pixels_near(image, st.AGENT_COLORS[AgentType.VEHICLE]) > 20


def test_png_without_highlight_has_no_candidate_colour(scenario, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    image = Image.open(render_scenario(scenario, tmp_path / "s.png", highlight=None))
    assert _pixels_near(image, st.CANDIDATE_COLOR, tol=8) == 0
    assert _pixels_near(image, st.SDC_COLOR) > 50


def test_png_accepts_explicit_index_and_callable(scenario, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    a = Image.open(render_scenario(scenario, tmp_path / "a.png", highlight=2))
    b = Image.open(render_scenario(scenario, tmp_path / "b.png", highlight=lambda s: 2))
    assert np.array_equal(np.asarray(a), np.asarray(b))
    assert _pixels_near(a, st.CANDIDATE_COLOR) > 50


def test_png_frame_changes_the_picture(scenario, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    first = np.asarray(Image.open(render_scenario(scenario, tmp_path / "a.png", frame=0)))
    last = np.asarray(Image.open(render_scenario(scenario, tmp_path / "b.png", frame=90)))
    assert not np.array_equal(first, last)


@pytest.mark.parametrize("frame", [-1, 91])
def test_png_frame_out_of_range(scenario, tmp_path: Path, frame: int) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(ScenarioValidationError, match="frame"):
        render_scenario(scenario, tmp_path / "s.png", frame=frame)
    assert not (tmp_path / "s.png").exists()


def test_png_bad_highlight(scenario, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(ScenarioValidationError, match="highlight"):
        render_scenario(scenario, tmp_path / "s.png", highlight=99)


def test_png_of_a_scenario_without_other_agents_or_lights(tmp_path: Path) -> None:
    s = make_scenario([], traffic_light=False, sdc_speed=0.0)
    assert Image.open(render_scenario(s, tmp_path / "s.png")).size == (880, 880)


def test_rendering_does_not_import_pyplot(tmp_path: Path) -> None:
    code = (
        "import sys; from tests.unit.scenario.builders import make_scenario; "
        "from alignadv.scenario.render import render_scenario, render_gif; s = make_scenario(); "
        f"render_scenario(s, r'{tmp_path / 'a.png'}'); render_gif(s, r'{tmp_path / 'a.gif'}', every=30); "
        "assert 'matplotlib.pyplot' not in sys.modules, 'pyplot imported'"
    )
    root = Path(__file__).resolve().parents[3]
    subprocess.run([sys.executable, "-c", code], check=True, cwd=root)


# --------------------------------------------------------------------------------------------
# GIF


def test_gif_frame_count_and_duration(scenario, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    path = render_gif(scenario, tmp_path / "s.gif", fps=5, every=4)
    image = Image.open(path)
    assert image.format == "GIF" and image.n_frames == math.ceil(91 / 4)
    assert image.info["duration"] == 200
    assert image.size == (540, 540)


def test_gif_of_91_frames_full_and_follow_views(scenario, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    # (no timed assertion: on a loaded 2-core machine one took 19 s against its 8 s bound; speed belongs in benchmarks)
    path = render_gif(scenario, tmp_path / "s.gif", every=1, view="full")  # blits over a cached map
    assert Image.open(path).n_frames == 91
    path = render_gif(scenario, tmp_path / "f.gif", every=1)  # the default follow window redraws each frame
    assert Image.open(path).n_frames == 91


def test_gif_keeps_key_colours(scenario, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    image = Image.open(render_gif(scenario, tmp_path / "s.gif", every=45))
    image.seek(1)  # PIL's palette lookup is approximate: a few units per channel
    assert _pixels_near(image, st.AGENT_COLORS[AgentType.CYCLIST], tol=6) > 0
    assert _pixels_near(image, st.CANDIDATE_COLOR, tol=6) > 0


def test_gif_bad_arguments(scenario, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(ScenarioValidationError):
        render_gif(scenario, tmp_path / "s.gif", every=0)


# --------------------------------------------------------------------------------------------
# helpers


def test_box_corners_rotate_with_heading() -> None:
    corners = box_corners(np.array([[1.0, 2.0]]), np.array([0.0]), np.array([4.0]), np.array([2.0]))
    np.testing.assert_allclose(corners[0], [[3, 3], [-1, 3], [-1, 1], [3, 1]])
    turned = box_corners(np.zeros((1, 2)), np.array([np.pi / 2]), np.array([4.0]), np.array([2.0]))
    np.testing.assert_allclose(turned[0], [[-1, 2], [-1, -2], [1, -2], [1, 2]], atol=1e-12)


def test_visible_selects_polylines_meeting_the_bounds() -> None:
    near, far, through = np.array([[0, 0], [10, 0]]), np.array([[100, 100], [110, 100]]), np.array([[-50, 5], [50, 5]])
    parts = [near, far, np.zeros((0, 2)), through]
    lines = Polylines.from_list(parts, ["a", "b", "empty", "through"], [0, 0, 0, 0])
    assert visible(lines, (-1.0, 20.0, -1.0, 20.0)).tolist() == [0, 3]
    assert visible(Polylines.empty(), (0.0, 1.0, 0.0, 1.0)).tolist() == []


def test_compute_view_caps_and_keeps_must_points_inside() -> None:
    must = np.array([[0.0, 0.0], [-20.0, 0.0]])
    cover = np.stack([np.linspace(0, 400, 50), np.zeros(50)], axis=1)
    view = compute_view(must, cover, max_half=90.0)
    assert view.half == 90.0
    xmin, xmax, _, _ = view.bounds
    assert xmin <= -20.0 - 12.0 + 1e-9 and xmax >= 12.0
    small = compute_view(np.zeros((1, 2)), np.array([[10.0, 0.0]]))
    assert small.half == 30.0 and small.cx == pytest.approx(5.0)


def test_short_id() -> None:
    assert short_id("1234") == "1234"
    assert short_id("c1958768d48640948f6053d04cffd35b") == "c1958768d…"


# --------------------------------------------------------------------------------------------
# real data


@pytest.mark.realdata
def test_render_real_files(real_files: list, tmp_path: Path) -> None:
    from alignadv.scenario.dataset import load_scenario

    picks = [next(p for p in real_files if "waymo" in str(p)), next(p for p in real_files if "nuscenes" in str(p))]
    for path in picks:
        s = load_scenario(path)
        png = render_scenario(s, tmp_path / f"{s.id}.png")
        assert Image.open(png).size == (880, 880)
        gif = render_gif(s, tmp_path / f"{s.id}.gif", every=10)
        assert Image.open(gif).n_frames == math.ceil(s.num_frames / 10)
