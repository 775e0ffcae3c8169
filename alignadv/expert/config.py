"""Constants of the privileged experts (paper appendix "Rule-based expert policy", §4.2).

Every number the experts use lives in `ExpertConfig` with its unit and the reason for its value
(the table in `alignadv/expert/__init__.py` and docs/expert.md repeats them). The paper fixes only
η_rc = 0.85; it names the prediction horizon H, the perception radius, the intersection speed limit
and the PID controllers without giving values, so those are ours, chosen as stated per field.
This module holds data only and must never run a rollout.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from alignadv.sim.config import SimConfig


@dataclass(frozen=True)
class ExpertConfig:
    """Rule-based expert (rule.py), search expert (search.py) and verdict (evaluate.py) constants."""

    # ---- verdict (paper eq. I_solvable)
    eta_rc: float = 0.85
    """η_rc, route completion a solvable scenario needs (paper Table 2)."""

    # ---- forecast (appendix: privileged future over horizon H)
    horizon: int = 30
    """H, frames (3.0 s at 10 Hz) of privileged agent futures and of the ego forecast. The paper gives no
    value; 3 s covers a full stop from 80 km/h at the 8 m/s² emergency brake (2.8 s)."""
    check_stride: int = 2
    """Forecast frames between overlap tests (every 0.2 s): halves the cost; the box margin covers the gap."""
    box_margin: float = 0.35
    """m added to the ego's half length and half width in the forecast test: ≥ half the 0.2 s travel of a
    3.5 m/s relative speed, and a safety buffer against the forecast's model error."""

    # ---- reference speed
    perception_radius: float = 50.0
    """m, vehicles whose speeds make up V_flow (the simulator's TTC / lidar range)."""
    flow_percentile: float = 75.0
    """v_dyn = this percentile of V_flow (paper appendix)."""
    pace_lead: float = 1.0
    """s; v_pace = (logged SDC arclength at t + this − ego arclength) / this: the speed that regains the log's
    progress along the route in this time (our addition: RC is measured against the 9 s log)."""
    v_max: float = 80.0 / 3.6
    """m/s, upper bound of every target (the vehicle's engine cut at 80 km/h)."""

    # ---- intersection limit (appendix: dot products of consecutive waypoint directions)
    curve_lookahead: float = 25.0
    """m of reference path ahead scanned for a high-curvature segment (braking from 15 to 8 m/s at 3 m/s²)."""
    curve_spacing: float = 5.0
    """m between the waypoints whose consecutive directions are compared."""
    curve_cos: float = 0.966
    """A dot product below cos(15°) between consecutive 5 m directions (radius < 19 m) marks an intersection turn."""
    intersection_speed: float = 8.33
    """m/s (30 km/h) speed limit near a detected turn: a_lat = v²/R ≈ 3.7 m/s² at R = 19 m, well under grip 8.5."""

    # ---- traffic lights
    light_lateral: float = 2.0
    """m; a stop point within this lateral distance of the reference path controls the route."""
    light_heading_cos: float = 0.7
    """The controlled lane must run within 45° of the route direction at the stop point."""
    light_lookahead: float = 40.0
    """m ahead on the route within which a red light sets the target to 0."""
    stop_margin: float = 1.5
    """m between the ego front and the stop point where the ego aims to stand."""
    stop_deceleration: float = 3.0
    """m/s²; the target speed before a red light is sqrt(2 · this · distance left) (a comfortable stop)."""
    max_stop_deceleration: float = 6.0
    """m/s²; a red light that would need more than this (too close) is driven through (dilemma zone)."""

    # ---- threat classification
    rear_closing_speed: float = 2.0
    """m/s; a rear threat must close faster than this (longitudinal relative velocity) for evasive acceleration."""
    emergency_time: float = 3.0
    """s; frontal / lateral threats whose first predicted overlap comes sooner than this trigger v_target = 0."""

    # ---- PID (decoupled; SAGE autopilot structure, gains re-tuned for our action mapping)
    long_kp: float = 2.0
    """(m/s²)/(m/s), speed-error gain: a 1 m/s error asks 2 m/s² (full brake from 5.6 m/s error)."""
    long_ki: float = 0.2
    """(m/s²)/m, integral gain on speed error (removes the coast-drag offset)."""
    long_kd: float = 0.0
    """(m/s²)/(m/s²); 0: the speed signal is clean (no sensor noise) and the step is first order."""
    long_integral_limit: float = 3.0
    """m, anti-windup bound of the speed-error integral."""
    lat_kp: float = 1.0
    """Weight of the pure-pursuit proportional law δ = atan(2 L sin α / L_d) on heading error α."""
    lat_ki: float = 0.05
    """rad/(rad·s), integral gain on heading error (small: the P term already tracks curves)."""
    lat_kd: float = 0.02
    """rad/(rad/s), derivative gain on heading error (damps the yaw response)."""
    lat_integral_limit: float = 0.5
    """rad·s, anti-windup bound of the heading-error integral."""
    lookahead_time: float = 0.6
    """s; look-ahead distance L_d = max(min_lookahead, this × speed) (as the simulator's tracking controller)."""
    min_lookahead: float = 4.0
    """m, shortest look-ahead distance (about 1.6 wheelbases: no oscillation at low speed)."""
    max_brake: float = 8.0
    """m/s², strongest deceleration the longitudinal controller asks (emergency brake, under the 11.2 tyre limit)."""

    # ---- search expert (search.py)
    search_accels: tuple[float, ...] = (-8.0, -4.0, -2.0, 0.0, 1.5, 2.9)
    """m/s², constant-acceleration profiles of the search library (hard brake ... full throttle)."""
    search_hold: float = 3.0
    """s each acceleration is held before returning to the pace target."""
    search_offsets: tuple[float, ...] = (0.0, -1.75, 1.75)
    """m lateral offsets from the reference path (left −, right +, MetaDrive's sign): half a lane each way."""


def verdict_sim(sim: SimConfig) -> SimConfig:
    """The simulator settings of a solvability rollout: `sim` with every crash terminating the episode.

    A collision decides the verdict (unsolvable) whatever follows, and with the contact response the ego's
    motion after a vehicle contact depends on the world, which the ego-first `sim.decoupled` rollout cannot
    see; ending at the first crash keeps that rollout exact and skips work that cannot change the verdict.
    """
    return replace(sim, crash_vehicle_done=True, crash_object_done=True, crash_human_done=True)
