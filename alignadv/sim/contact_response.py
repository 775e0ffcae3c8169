"""What happens to the ego when it hits a vehicle: blocked and pushed, not driving through.

In MetaDrive the ego and the replayed traffic are rigid bodies: at a contact Bullet's solver stops the ego
(its speed drops by 20–90 % within a step or two), pushes it aside, and the traffic car, re-placed on its log
every step, keeps coming. Our background agents are the log itself, so the response is one impulse per step
on the ego alone, against the vehicle it overlaps most:

1. the minimum translation vector of the two oriented boxes (separating-axis test over the four face
   normals) gives the contact normal n (from the other car to the ego) and the penetration depth;
2. the contact point is the centre of the contact patch (the middle of the penetration along n, the middle of
   the two boxes' overlap across it); the relative velocity of the ego's contact point (with its yaw rate)
   against the other car's logged velocity is u;
3. if the ego approaches (u·n < 0), an inelastic impulse j n (restitution 0, as Bullet's default) between
   the ego (mass, yaw inertia at the lever arm) and a body of `contact_other_mass` (2200 kg: MetaDrive's
   traffic cars are re-placed on their log every step and push harder than their 800–1600 kg; `inf` treats
   the log as immovable; fitted to MetaDrive's recorded crashes, `SimConfig` docstring) plus Coulomb friction
   (`contact_friction`, 0.25: Bullet's product of the bodies' 0.5) change the ego's velocity and yaw rate;
4. the ego is moved out of the overlap along n (depth + 1 cm), its reported pose and its chassis alike.

The crash still counts: the caller detects contacts (`contacts.agent_contacts`) before the response and
keeps those flags; only rows that hit a vehicle are looked at, so the response costs nothing on other
steps. Pedestrians, cyclists and objects do not block the ego (MetaDrive's ego drives through them in
the recorded cases). `SimConfig.contact_response` False restores the earlier behaviour (the ego passes
through). Pure function of its arguments.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from alignadv.sim.batch import AgentFrame
from alignadv.sim.config import SimConfig
from alignadv.sim.contacts import Ego
from alignadv.sim.dynamics import EgoMotion

F32 = np.float32
PUSH_MARGIN = 0.01
"""m beyond the penetration depth the ego is moved, so the boxes no longer overlap after the push."""


def _axes(c: NDArray, s: NDArray) -> tuple[NDArray, NDArray]:
    """(along, across) unit axes [..., 2] of boxes with heading cos c / sin s."""
    return np.stack([c, s], -1), np.stack([-s, c], -1)


def _radius(axis: NDArray, u: NDArray, w: NDArray, hl: NDArray, hw: NDArray) -> NDArray:
    """Half extent of boxes (axes u, w, half sizes hl, hw) projected on `axis` [..., 2]."""
    return hl * np.abs(np.sum(u * axis, -1)) + hw * np.abs(np.sum(w * axis, -1))


def _patch_centre(
    ego_c: NDArray, other_c: NDArray, normal: NDArray, ego: tuple[NDArray, ...], other: tuple[NDArray, ...],
    depth: NDArray,
) -> NDArray:  # fmt: skip
    """The centre of the contact patch [P, 2]: along the normal, the middle of the penetration; across it, the
    middle of the overlap of the two boxes' extents (a face-on contact pushes through the centre of the shared
    face, a corner contact at the corner)."""
    tangent = np.stack([-normal[:, 1], normal[:, 0]], -1)
    e_t, o_t = np.sum(ego_c * tangent, -1), np.sum(other_c * tangent, -1)
    re, ro = _radius(tangent, *ego), _radius(tangent, *other)
    lo, hi = np.maximum(e_t - re, o_t - ro), np.minimum(e_t + re, o_t + ro)
    across = np.where(hi >= lo, 0.5 * (lo + hi), 0.5 * (e_t + o_t))
    face = np.sum(other_c * normal, -1) + _radius(normal, *other)  # the hit car's face the ego presses into
    along = face - 0.5 * depth
    return along[:, None] * normal + across[:, None] * tangent


def respond(
    frame: AgentFrame,
    ego: Ego,
    motion: EgoMotion,
    d: tuple[NDArray, NDArray, NDArray],
    config: SimConfig,
    hits: NDArray[np.intp],
) -> EgoMotion:
    """The motion after the response to the overlapping (environment, vehicle) pairs `hits` (flat indices
    b · N + m: `contacts.AgentContacts.vehicle_hits`); rows without a hit are returned unchanged."""
    n = frame.valid.shape[1]
    dx, dy, _ = d
    idx = np.asarray(hits, np.intp)
    if not len(idx):
        return motion
    b = idx // n
    delta = -np.stack([np.take(dx, idx), np.take(dy, idx)], -1).astype(np.float64)  # other -> ego
    u1, w1 = _axes(ego.cs[b, 0].astype(np.float64), ego.cs[b, 1].astype(np.float64))
    h2 = np.take(frame.heading, idx).astype(np.float64)
    u2, w2 = _axes(np.cos(h2), np.sin(h2))
    hl1, hw1 = ego.half[b, 0].astype(np.float64), ego.half[b, 1].astype(np.float64)
    half2 = np.take(frame.half.reshape(-1, 2), idx, axis=0).astype(np.float64)
    hl2, hw2 = half2[:, 0], half2[:, 1]
    axes = np.stack([u1, w1, u2, w2], 1)  # [P, 4, 2]
    overlap = (
        _radius(axes, u1[:, None], w1[:, None], hl1[:, None], hw1[:, None])
        + _radius(axes, u2[:, None], w2[:, None], hl2[:, None], hw2[:, None])
        - np.abs(np.sum(delta[:, None] * axes, -1))
    )  # [P, 4]
    k = np.argmin(overlap, axis=1)
    depth = overlap[np.arange(len(idx)), k]
    inside = depth > 0
    if not inside.any():
        return motion
    # per environment, the deepest overlapping vehicle
    order = np.lexsort((-depth, b))
    order = order[inside[order]]
    rows, first = np.unique(b[order], return_index=True)
    pick = order[first]
    axis = axes[pick, k[pick]]
    sign = np.sign(np.sum(delta[pick] * axis, -1))
    normal = axis * np.where(sign == 0, 1.0, sign)[:, None]
    ego_c = motion.xy[rows].astype(np.float64)
    point = _patch_centre(ego_c, ego_c - delta[pick], normal, (u1[pick], w1[pick], hl1[pick], hw1[pick]),
                          (u2[pick], w2[pick], hl2[pick], hw2[pick]), depth[pick])  # fmt: skip
    other_velocity = np.take(frame.vel.reshape(-1, 2), idx[pick], 0)
    return _impulse(motion, rows, point - ego_c, normal, depth[pick], other_velocity, config)


def _impulse(
    motion: EgoMotion,
    rows: NDArray[np.intp],
    r: NDArray[np.float64],
    normal: NDArray[np.float64],
    depth: NDArray[np.float64],
    other_velocity: NDArray,
    config: SimConfig,
) -> EgoMotion:
    """Apply the inelastic contact impulse and the push-out to the rows `rows` of `motion` (module docstring)."""
    p = config.raycast
    mass = p.mass
    izz = mass / 12.0 * (p.width**2 + p.length**2)
    inv_other = 0.0 if np.isinf(config.contact_other_mass) else 1.0 / config.contact_other_mass
    chassis = motion.chassis.astype(np.float64)
    v = chassis[rows, 7:9].copy() if config.dynamics == "raycast" else motion.velocity[rows].astype(np.float64)
    omega = chassis[rows, 12] if config.dynamics == "raycast" else np.zeros(len(rows))
    u = v + np.stack([-omega * r[:, 1], omega * r[:, 0]], -1) - other_velocity
    tangent = np.stack([-normal[:, 1], normal[:, 0]], -1)

    def inv_eff(dirn: NDArray) -> NDArray:
        cross = r[:, 0] * dirn[:, 1] - r[:, 1] * dirn[:, 0]
        return 1.0 / mass + cross * cross / izz + inv_other

    un = np.sum(u * normal, -1)
    j = np.where(un < 0, -un / inv_eff(normal), 0.0)
    ut = np.sum(u * tangent, -1)
    jt = np.clip(-ut / inv_eff(tangent), -config.contact_friction * j, config.contact_friction * j)
    impulse = j[:, None] * normal + jt[:, None] * tangent
    v_new = v + impulse / mass
    omega_new = omega + (r[:, 0] * impulse[:, 1] - r[:, 1] * impulse[:, 0]) / izz
    push = (depth + PUSH_MARGIN)[:, None] * normal
    xy = motion.xy.copy()
    xy[rows] = (xy[rows] + push).astype(F32)
    velocity = motion.velocity.copy()
    velocity[rows] = v_new.astype(F32)
    speed = motion.speed.copy()
    if config.dynamics == "raycast":
        speed[rows] = np.hypot(v_new[:, 0], v_new[:, 1]).astype(F32)
    else:  # the bicycle has no sideslip: keep the forward component, no reverse
        h = motion.heading[rows].astype(np.float64)
        speed[rows] = np.maximum(v_new[:, 0] * np.cos(h) + v_new[:, 1] * np.sin(h), 0.0).astype(F32)
        velocity[rows] = (speed[rows, None] * np.stack([np.cos(h), np.sin(h)], -1)).astype(F32)
    new_chassis = motion.chassis.copy()
    new_chassis[rows, 0:2] = (chassis[rows, 0:2] + push).astype(F32)
    new_chassis[rows, 7:9] = velocity[rows]
    if config.dynamics == "raycast":
        new_chassis[rows, 12] = omega_new.astype(F32)
    return replace(motion, xy=xy, velocity=velocity, speed=speed, chassis=new_chassis)
