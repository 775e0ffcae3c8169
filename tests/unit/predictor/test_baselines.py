"""The history and static baselines of the predictor registry (paper §5): p̂ in [0, 1], the documented rules."""

from __future__ import annotations

import pytest

from alignadv.predictor import PREDICTORS, PredictorError, PredictorInputs, make_predictor


def test_registry_names_the_baselines_and_refuses_unknown_names() -> None:
    assert {"capability", "history", "static"} <= set(PREDICTORS)
    with pytest.raises(PredictorError, match=r"unknown predictor 'oracle' \(known: capability, history, static"):
        make_predictor("oracle")


def test_history_is_the_mean_of_the_last_window_with_prior_for_unplayed() -> None:
    p = make_predictor("history", window=3)
    inputs = PredictorInputs(ids=("a", "b", "c"), successes={"a": [False, True, True, False], "b": []})
    assert p.predict(inputs) == {"a": pytest.approx(2 / 3), "b": 0.5, "c": 0.5}  # last 3: T, T, F
    with pytest.raises(PredictorError):
        make_predictor("history", window=0)


def test_static_is_one_over_the_score_monotone_and_set_independent() -> None:
    p = make_predictor("static")
    got = p.predict(PredictorInputs(ids=("calm", "busy"), static_scores={"calm": 1.0, "busy": 4.0}))
    assert got == {"calm": 1.0, "busy": 0.25}
    alone = p.predict(PredictorInputs(ids=("busy",), static_scores={"busy": 4.0}))
    assert alone["busy"] == got["busy"]
    with pytest.raises(PredictorError, match="no static score for x"):
        p.predict(PredictorInputs(ids=("x",)))
    with pytest.raises(PredictorError, match="expected finite >= 1"):
        p.predict(PredictorInputs(ids=("x",), static_scores={"x": 0.5}))
