"""Issue 11, case 7 (evaluation input): a bundle is checked completely before use, and a policy with
non-finite weights is refused instead of "evaluating" with success rate 1.0."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch

from alignadv.errors import PolicyBundleError
from alignadv.rl.bundle import BUNDLE_FILE, WEIGHTS_FILE, PolicyBundle, export_bundle
from alignadv.rl.bundle_schema import MAX_PARAMETERS
from tests.unit.cli.runner import run
from tests.unit.rl.test_bundle import module_state


@pytest.fixture
def bundle(tmp_path: Path) -> Path:
    return export_bundle(
        tmp_path / "bundle",
        module_state=module_state([8, 8]),
        observation_space=gym.spaces.Box(-np.inf, np.inf, (6,), np.float32),
        action_space=gym.spaces.Box(-1.0, 1.0, (2,), np.float32),
        actor_hiddens=[8, 8],
        critic_hiddens=[8, 8],
        meta={"env_spec": {"split": "test", "observation": "cat"}},
    )


def edit(bundle: Path, change: Callable[[dict[str, Any]], Any]) -> None:
    doc = json.loads((bundle / BUNDLE_FILE).read_text())
    new = change(doc)  # a change returning a list replaces the whole document
    (bundle / BUNDLE_FILE).write_text(json.dumps(new if isinstance(new, list) else doc))


def refused(bundle: Path, message: str) -> str:
    with pytest.raises(PolicyBundleError) as info:
        PolicyBundle.load(bundle)
    text = str(info.value)
    assert message in text and str(bundle) in text and "\n" not in text, text
    return text


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda d: [1, 2], "holds a list, expected an object"),
        (lambda d: d.pop("architecture"), "architecture: Field required"),
        (lambda d: d["architecture"].update(obs_dim=-6), "architecture.obs_dim"),
        (lambda d: d["architecture"].update(actor_hiddens=[8, 0]), "architecture.actor_hiddens.1"),
        (lambda d: d["architecture"].update(obs_dim=7), "do not match the spaces' sizes"),
        (lambda d: d["architecture"].update(hidden_activation="tanh"), "hidden_activation"),
        (lambda d: d["observation_space"].update(low=[0.0]), "low/high have 1/6 values"),
        (lambda d: d["action_space"].update(low=[2.0, 2.0]), "low bound is above its high bound"),
        (lambda d: d.update(format_version=2), "unknown format_version 2"),
        (lambda d: d["architecture"].update(actor_hiddens=[65_536] * 16), f"more than {MAX_PARAMETERS:,}"),
    ],
    ids=[
        "list",
        "no-architecture",
        "negative-size",
        "zero-hidden",
        "size-mismatch",
        "activation",
        "bounds-length",
        "bounds-order",
        "version",
        "too-many-parameters",
    ],
)
def test_a_malformed_bundle_json_is_refused(
    bundle: Path, change: Callable[[dict[str, Any]], Any], message: str
) -> None:
    edit(bundle, change)
    refused(bundle, message)


def test_an_empty_or_oversized_weights_file_is_refused_before_torch_reads_it(bundle: Path) -> None:
    (bundle / WEIGHTS_FILE).write_bytes(b"")
    refused(bundle, "weights.pt is empty (0 bytes)")
    (bundle / WEIGHTS_FILE).write_bytes(b"\x00" * (3 << 20))
    refused(bundle, "more than its architecture needs")
    (bundle / WEIGHTS_FILE).write_bytes(b"not a zip file at all")
    refused(bundle, "cannot read weights.pt")


def test_weights_with_the_wrong_networks_or_shapes_are_refused(bundle: Path) -> None:
    weights = torch.load(bundle / WEIGHTS_FILE, weights_only=True)
    torch.save({"actor": weights["actor"]}, bundle / WEIGHTS_FILE)
    refused(bundle, "must hold ['actor', 'qf', 'qf_twin']")
    weights["qf"] = {k: torch.zeros(3) for k in weights["qf"]}
    torch.save(weights, bundle / WEIGHTS_FILE)
    refused(bundle, "weights of 'qf' do not fit the architecture")


@pytest.mark.parametrize("value", [float("nan"), float("inf")])
def test_non_finite_weights_are_refused(bundle: Path, value: float) -> None:
    weights = torch.load(bundle / WEIGHTS_FILE, weights_only=True)
    weights["actor"] = {k: torch.full_like(v, value) for k, v in weights["actor"].items()}
    torch.save(weights, bundle / WEIGHTS_FILE)
    refused(bundle, "weights of 'actor' hold")


def _no_ray(monkeypatch: pytest.MonkeyPatch) -> None:
    from alignadv.rl import train

    def fail(*args: object, **kwargs: object) -> float:
        raise AssertionError("Ray was started")

    monkeypatch.setattr(train, "init_ray", fail)


def test_evaluate_checks_the_bundle_before_ray_starts(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], bundle: Path, tmp_path: Path
) -> None:
    _no_ray(monkeypatch)
    (tmp_path / "notabundle").mkdir()
    (tmp_path / "notabundle" / "readme.txt").write_text("hi")
    r = run(monkeypatch, capsys, "evaluate", str(tmp_path / "notabundle"))
    assert r.code == PolicyBundleError.exit_code
    r.one_line_error("neither a policy bundle", "nor an RLlib checkpoint")
    (bundle / WEIGHTS_FILE).write_bytes(b"")
    run(monkeypatch, capsys, "evaluate", str(bundle)).one_line_error("weights.pt is empty")


def test_evaluate_refuses_an_all_nan_policy(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], bundle: Path
) -> None:
    _no_ray(monkeypatch)
    weights = torch.load(bundle / WEIGHTS_FILE, weights_only=True)
    weights = {net: {k: torch.full_like(v, float("nan")) for k, v in sd.items()} for net, sd in weights.items()}
    torch.save(weights, bundle / WEIGHTS_FILE)
    run(monkeypatch, capsys, "evaluate", str(bundle), "--json").one_line_error("non-finite value(s)")


def test_evaluate_checks_the_recorded_env_spec_and_split(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], bundle: Path
) -> None:
    _no_ray(monkeypatch)
    run(monkeypatch, capsys, "evaluate", str(bundle), "--split", "validation").one_line_error(
        "split 'validation' is not in the synthesised default set"
    )
    edit(bundle, lambda d: d["meta"].update(env_spec={"observation": "lidar"}))
    run(monkeypatch, capsys, "evaluate", str(bundle)).one_line_error("meta.env_spec", "unknown observation preset")
