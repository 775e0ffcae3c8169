"""Curved road family: a two-way road whose reference line bends through one or two curves.

The curvature profile is piecewise linear - straight, a clothoid transition (curvature ramps over
30-60 m, as road design requires), a constant-radius arc (R = 80-400 m urban, 250-700 m freeway), a
transition back - and with probability 0.4 a second, opposite curve (an S-bend). Curve speeds follow from the lateral
acceleration cap (`tables.A_LAT_COMFORT`). Draws from the generator given; never simulates.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from alignadv.scenario.synth.families.common import corridor_length, draw_style, sdc_on_corridor
from alignadv.scenario.synth.families.corridor import CorridorSpec, build_corridor
from alignadv.scenario.synth.network import Network
from alignadv.scenario.synth.paths import GRID_M, integrate_curvature

MAX_TURN_RAD: float = 2.2
"""Radians: total heading change per curve is capped here (no hairpins)."""


def curvature_profile(
    rng: np.random.Generator, length: float, radius_range: tuple[float, float]
) -> NDArray[np.float64]:
    """Curvature (1/m) every GRID_M metres over `length` metres; radii drawn from radius_range (m)."""
    s = np.arange(int(np.ceil(length / GRID_M)) + 1) * GRID_M
    knots_s, knots_k = [0.0], [0.0]
    pos, sign = float(rng.uniform(40.0, 120.0)), float(rng.choice([-1.0, 1.0]))
    for _ in range(2 if rng.random() < 0.4 else 1):
        radius = float(rng.uniform(*radius_range))
        ramp = float(rng.uniform(30.0, 60.0))
        arc_len = min(float(rng.uniform(60.0, 250.0)), MAX_TURN_RAD * radius)
        knots_s += [pos, pos + ramp, pos + ramp + arc_len, pos + 2 * ramp + arc_len]
        knots_k += [0.0, sign / radius, sign / radius, 0.0]
        pos += 2 * ramp + arc_len + float(rng.uniform(20.0, 80.0))
        sign = -sign
    knots_s.append(max(pos, length) + 1.0)
    knots_k.append(0.0)
    return np.interp(s, knots_s, knots_k)


def build(rng: np.random.Generator) -> Network:
    """A curved two-way road, 1-4 lanes per direction."""
    style = draw_style(rng, freeway_share=0.2)
    net = Network(family="curved")
    length = corridor_length(style.limit)
    kappa = curvature_profile(rng, length, (250.0, 700.0) if style.freeway else (80.0, 400.0))
    spec = CorridorSpec(ref=integrate_curvature(kappa), **style.corridor_kwargs(rng))
    fwd, _ = build_corridor(net, rng, spec)
    sdc_on_corridor(net, rng, fwd, style)
    net.metadata.update(style.metadata())
    net.metadata["min_radius_m"] = f"{1.0 / max(np.abs(kappa).max(), 1e-6):.0f}"
    return net
