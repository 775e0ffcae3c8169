"""Paper-sized stratified splits; polyline primitives."""

from __future__ import annotations

import numpy as np
import pytest

from alignadv.errors import SynthesisError
from alignadv.scenario.synth.paths import (
    GRID_M,
    connector,
    corridor_lane,
    cumulative_length,
    headings,
    integrate_curvature,
)
from alignadv.scenario.synth.splits import split_sizes, stratified_split


def test_split_sizes() -> None:
    assert split_sizes(480) == (382, 98)
    assert split_sizes(100, test=30) == (70, 30) and split_sizes(100, train=90) == (90, 10)
    assert split_sizes(10, test_fraction=0.5) == (5, 5)
    for bad in ({"train": 5, "test": 6}, {"test": 11}, {"test_fraction": 1.5}, {"test": 2, "test_fraction": 0.2}):
        with pytest.raises(SynthesisError):
            split_sizes(10, **bad)  # type: ignore[arg-type]


def test_stratified_split_covers_every_family() -> None:
    fams = ["a"] * 50 + ["b"] * 30 + ["c"] * 20
    ids = [f"s{i}" for i in range(100)]
    split = stratified_split(ids, fams, 20, seed=0)
    assert len(split["test"]) == 20 and len(split["train"]) == 80 and not set(split["test"]) & set(split["train"])
    test_fams = [fams[ids.index(i)] for i in split["test"]]
    assert (test_fams.count("a"), test_fams.count("b"), test_fams.count("c")) == (10, 6, 4)
    assert stratified_split(ids, fams, 20, seed=0) == split and stratified_split(ids, fams, 20, seed=1) != split


def test_connector_meets_both_poses() -> None:
    p0, p1 = np.array([0.0, 0.0]), np.array([10.0, 10.0])
    pts = connector(p0, 0.0, p1, np.pi / 2)
    np.testing.assert_allclose(pts[0], p0)
    np.testing.assert_allclose(pts[-1], p1)
    h = headings(pts)
    assert abs(h[0]) < 0.05 and abs(h[-1] - np.pi / 2) < 0.05
    assert np.allclose(np.diff(cumulative_length(pts)), np.diff(cumulative_length(pts))[0], atol=0.02)


def test_corridor_lanes_share_stations_on_curves() -> None:
    ref = integrate_curvature(np.full(401, 1.0 / 100.0))  # a 200 m arc of radius 100 m
    inner, outer = corridor_lane(ref, 3.5), corridor_lane(ref, -3.5)
    np.testing.assert_array_equal(inner.stations, outer.stations)
    assert np.isclose(inner.stations[-1], 400 * GRID_M)
    lengths = cumulative_length(inner.points)[-1], cumulative_length(outer.points)[-1]
    assert lengths[0] < 200.0 < lengths[1]  # the inner lane is shorter, stations stay shared
