"""Library chatter (Ray/RLlib, MLflow, warnings) goes to the job's log file and comes back afterwards."""

from __future__ import annotations

import logging
import warnings
from pathlib import Path

import pytest

from alignadv.rl.run_log import library_logs_to


def test_library_loggers_and_warnings_go_to_the_file_and_are_restored(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    rllib = logging.getLogger("ray.rllib.test_child")  # like RLlib: its own stream handler, no propagation
    stream = logging.StreamHandler()
    rllib.addHandler(stream)
    rllib.propagate = False
    try:
        with library_logs_to(tmp_path / "run" / "train.log") as path:
            rllib.warning("You are running TD3 on the new API stack!")
            logging.getLogger("mlflow.store.db.utils").warning("Creating initial MLflow database tables...")
            warnings.warn("a deprecation from somewhere", UserWarning, stacklevel=1)
        text = path.read_text()
        assert "You are running TD3" in text and "Creating initial MLflow" in text and "a deprecation" in text
        assert capsys.readouterr().err == ""  # nothing reached the terminal
        assert rllib.handlers == [stream] and rllib.propagate is False  # put back as it was
        rllib.warning("after the job")
        assert "after the job" in capsys.readouterr().err and "after the job" not in path.read_text()
    finally:
        rllib.removeHandler(stream)
        rllib.propagate = True
