"""Curved road family: a two-way road whose reference line bends through one to three curves.

The curvature profile is piecewise linear - straight, a clothoid transition (curvature ramps over
15-60 m, as road design requires), a constant-radius arc, a transition back - with up to two more
curves of alternating direction (S-bends, winding streets). Radii are log-uniform (tight curves as
common as wide ones): 30-400 m urban (never tighter than the road's half width + 20 m, so every lane
keeps a radius of at least 20 m), 250-700 m freeway. Curve speeds follow from the lateral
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
    for _ in range(int(rng.choice([1, 2, 3], p=[0.4, 0.4, 0.2]))):
        radius = float(np.exp(rng.uniform(*np.log(radius_range))))
        ramp = float(rng.uniform(0.5, 1.0)) * min(60.0, radius)
        arc_len = min(float(rng.uniform(60.0, 250.0)), MAX_TURN_RAD * radius)
        knots_s += [pos, pos + ramp, pos + ramp + arc_len, pos + 2 * ramp + arc_len]
        knots_k += [0.0, sign / radius, sign / radius, 0.0]
        pos += 2 * ramp + arc_len + float(rng.uniform(20.0, 80.0))
        sign = -sign
    knots_s.append(max(pos, length) + 1.0)
    knots_k.append(0.0)
    return np.interp(s, knots_s, knots_k)


URBAN_RADIUS_M: tuple[float, float] = (30.0, 400.0)
"""Metres: radius range of urban curves (the lower end rises with the road's width)."""
FREEWAY_RADIUS_M: tuple[float, float] = (250.0, 700.0)
"""Metres: radius range of freeway curves."""


def build(rng: np.random.Generator) -> Network:
    """A curved two-way road, 1-6 lanes per direction."""
    style = draw_style(rng, freeway_share=0.1)
    net = Network(family="curved")
    length = corridor_length(style.limit)
    tightest = max(URBAN_RADIUS_M[0], style.lanes * style.width + 20.0)
    radii = FREEWAY_RADIUS_M if style.freeway else (tightest, URBAN_RADIUS_M[1])
    kappa = curvature_profile(rng, length, radii)
    spec = CorridorSpec(ref=integrate_curvature(kappa), **style.corridor_kwargs(rng))
    fwd, _ = build_corridor(net, rng, spec)
    sdc_on_corridor(net, rng, fwd, style)
    net.metadata.update(style.metadata())
    net.metadata["min_radius_m"] = f"{1.0 / max(np.abs(kappa).max(), 1e-6):.0f}"
    return net
