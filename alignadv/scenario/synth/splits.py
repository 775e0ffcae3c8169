"""Train/test splits of a synthesised set: paper-sized by default (382 / 98 of 480), stratified by family.

The paper trains on 382 and tests on 98 of its 480 WOMD scenarios (Sec. 5); `split_sizes` keeps that
ratio for any n unless told otherwise, and `stratified_split` draws the test ids per road family in
proportion (largest remainder), so every family is in both splits. Deterministic by seed; pure.
"""

from __future__ import annotations

import numpy as np

from alignadv.errors import SynthesisError

PAPER_TRAIN, PAPER_TEST = 382, 98
"""Scenario counts of the paper's training and test sets (Sec. 5)."""


def split_sizes(
    n: int, train: int | None = None, test: int | None = None, test_fraction: float | None = None
) -> tuple[int, int]:
    """(train, test) counts for n scenarios: explicit counts (one or both; they must add up to n), or a
    test fraction, or by default the paper's 98/480. Raises SynthesisError when they do not fit."""
    if test_fraction is not None and (train is not None or test is not None):
        raise SynthesisError("give either --train/--test or --test-fraction, not both")
    if test_fraction is not None:
        if not 0.0 <= test_fraction <= 1.0:
            raise SynthesisError(f"--test-fraction must be in [0, 1], got {test_fraction}")
        test = round(n * test_fraction)
    elif train is None and test is None:
        test = round(n * PAPER_TEST / (PAPER_TRAIN + PAPER_TEST))
    if train is None:
        train = n - (test or 0)
    if test is None:
        test = n - train
    if train < 0 or test < 0 or train + test != n:
        raise SynthesisError(f"train ({train}) + test ({test}) must equal n ({n}), both >= 0")
    return train, test


def stratified_split(ids: list[str], families: list[str], test: int, seed: int) -> dict[str, list[str]]:
    """{"train": [...], "test": [...]} (ids in input order), `test` of them drawn per family in proportion."""
    names = sorted(set(families))
    fam = np.array(families)
    counts = np.array([np.count_nonzero(fam == f) for f in names])
    exact = test * counts / max(len(ids), 1)
    take = np.floor(exact).astype(int)
    take[np.argsort(-(exact - take), kind="stable")[: test - take.sum()]] += 1
    rng = np.random.default_rng([seed, 0x5B11])
    chosen: set[int] = set()
    for f, k in zip(names, take, strict=True):
        members = np.flatnonzero(fam == f)
        chosen.update(int(i) for i in rng.permutation(members)[:k])
    return {
        "train": [i for k, i in enumerate(ids) if k not in chosen],
        "test": [i for k, i in enumerate(ids) if k in chosen],
    }
