"""Straight multi-lane road family: an urban arterial (parking, pedestrians) or a freeway (median).

Paper context: the naturalistic base scenarios phi of Sec. 3-4 are logs like these; here car
following, lane changes (MOBIL) and oncoming traffic are the interactions. Draws its parameters
from the generator it is given and returns a Network; it never simulates.
"""

from __future__ import annotations

import numpy as np

from alignadv.scenario.synth.families.common import RoadStyle, corridor_length, draw_style, sdc_on_corridor
from alignadv.scenario.synth.families.corridor import CorridorSpec, build_corridor, straight_ref
from alignadv.scenario.synth.network import Network


def build(rng: np.random.Generator) -> Network:
    """A straight two-way road, 1-6 lanes per direction."""
    style = draw_style(rng, freeway_share=0.15)
    net = Network(family="straight")
    length = corridor_length(style.limit)
    spec = CorridorSpec(ref=straight_ref(length), **style.corridor_kwargs(rng))
    fwd, _bwd = build_corridor(net, rng, spec)
    sdc_on_corridor(net, rng, fwd, style)
    net.metadata.update(style.metadata())
    return net


__all__ = ["RoadStyle", "build"]
