"""Pictures of one generation: all K candidates coloured by verdict, the ego prior and the chosen variant.

`render_generation(base, g, prior, png, gif)` draws the base scenario's map at its current frame with every
candidate future of the adversary (green: the experts solve it; red: unsolvable; grey: not judged, vanilla
mode), the ego prior's trajectories (white, dashed) and the chosen candidate (magenta, thick); the GIF then
plays the chosen variant (the adversary driving its new future) over the same overlay. Matplotlib's object
API through `alignadv.scenario.render`'s scene drawing; never changes a scenario.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from alignadv.generator.generate import Generated
from alignadv.scenario import render_style as st
from alignadv.scenario.render import GIF_MAX_HALF_EXTENT_M, clock_text, draw_scene, play, write_gif
from alignadv.scenario.render_view import compute_view
from alignadv.scenario.types import Scenario, apply_variant

SOLVABLE_COLOR = "#37c871"
UNSOLVABLE_COLOR = "#e5484d"
UNJUDGED_COLOR = "#9aa0a6"
PRIOR_COLOR = "#ffffff"


def caption(g: Generated) -> str:
    """One line: mode, how many candidates are solvable, which was chosen and why."""
    k = len(g.candidates)
    judged = "" if g.verdicts is None else f", {int(np.sum(g.verdicts.solvable))}/{k} solvable"
    if g.choice is None or g.choice.index < 0 or g.variant is None:
        why = g.choice.reason if g.choice is not None else "no candidate"
        return f"{g.mode}: K={k}{judged}; base kept ({why})"
    return f"{g.mode}: K={k}{judged}; chosen #{g.choice.index} ({g.choice.reason}, score {g.variant.score:.3f})"


def render_generation(
    base: Scenario, g: Generated, prior: NDArray[np.floating], path_png: Path | str, path_gif: Path | str | None = None
) -> tuple[Path, Path | None]:
    """PNG (and GIF) of one generation (module docstring); `prior` float[P, F, 2+] ego trajectories."""
    shown = apply_variant(base, g.variant) if g.variant is not None else base
    positions = [np.asarray(v.position, np.float64) for v in g.candidates]
    cands = np.stack(positions) if positions else np.zeros((0, 1, 2))
    prior_xy = np.asarray(prior, np.float64)[..., :2]
    c = base.current_index
    now = np.vstack([base.agents.position[base.sdc_index, c], base.agents.position[g.adversary, c]])
    cover = np.vstack([cands.reshape(-1, 2), prior_xy[np.isfinite(prior_xy).all(-1)].reshape(-1, 2)])
    view = compute_view(now, cover, max_half=GIF_MAX_HALF_EXTENT_M)
    fig, canvas, layer, clock = draw_scene(shown, g.adversary, view, st.GIF_STYLE, trace=True, caption=caption(g))
    ax = fig.axes[0]
    for p in prior_xy:
        ok = np.isfinite(p).all(-1)
        ax.plot(p[ok, 0], p[ok, 1], color=PRIOR_COLOR, lw=1.0, ls=(0, (2, 2)), alpha=0.8, zorder=7.0)
    for j, traj in enumerate(cands):
        if g.verdicts is None:
            color = UNJUDGED_COLOR
        else:
            color = SOLVABLE_COLOR if bool(g.verdicts.solvable[j]) else UNSOLVABLE_COLOR
        ax.plot(traj[:, 0], traj[:, 1], color=color, lw=0.9, alpha=0.7, zorder=7.1)
    if g.variant is not None:
        v = np.asarray(g.variant.position, np.float64)
        ax.plot(v[:, 0], v[:, 1], color=st.CANDIDATE_COLOR, lw=2.6, zorder=7.2)
    layer.update(c)
    clock.set_text(clock_text(shown, c))
    png = Path(path_png)
    png.parent.mkdir(parents=True, exist_ok=True)
    canvas.print_png(str(png))
    if path_gif is None:
        return png, None

    def update(frame: int) -> None:
        layer.update(frame)
        clock.set_text(clock_text(shown, frame))

    images = play(fig, canvas, [*layer.artists, clock], range(c, shown.num_frames, 2), update)
    return png, write_gif(images, Path(path_gif), 10)


__all__ = ["caption", "render_generation"]
