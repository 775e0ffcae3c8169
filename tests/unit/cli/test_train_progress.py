"""What `alignadv train` shows while it works: the live display's content and the plain lines."""

from __future__ import annotations

import io

from rich.console import Console

from alignadv.cli.train_progress import LiveProgress, PlainProgress, eval_text, train_text

EVAL = {"env_steps": 25_000, "crash_rate": 0.224, "rc": 0.944, "reward": 77.8, "success_rate": 0.878}
STATS = {"episodes": 100.0, "crash_rate": 0.31, "rc": 0.8}


def console() -> tuple[Console, io.StringIO]:
    buf = io.StringIO()
    return Console(file=buf, force_terminal=True, width=160, color_system=None), buf


def test_texts() -> None:
    assert eval_text(EVAL) == "eval @ 25000: crash 0.224 rc 0.944 reward 77.8 success 0.878"
    assert train_text(STATS) == "train (last 100 episodes): crash 0.31 rc 0.80" and train_text({}) == ""


def test_the_live_display_shows_steps_rate_eta_last_eval_and_training_crash_rc() -> None:
    con, buf = console()
    with LiveProgress(con) as live:
        live.note("ray 2.1 s; starting at 0 env steps (fresh)")
        live.started(0, 50_000, "fresh")
        for steps in range(0, 25_001, 5_000):
            live.stepped(steps, STATS)
        live.evaluated(EVAL)
        live.stepped(30_000, STATS)
        live.live.refresh()
    out = buf.getvalue()
    assert "ray 2.1 s; starting at 0 env steps (fresh)" in out and eval_text(EVAL) in out
    assert "30000/50000" in out and "env steps" in out and "steps/s" in out and "ETA" in out
    assert f"last {eval_text(EVAL)}" in out and "train (last 100 episodes): crash 0.31 rc 0.80" in out


def test_plain_progress_prints_notes_evals_and_a_heartbeat_every_tenth() -> None:
    con, buf = console()
    with PlainProgress(con) as plain:
        plain.started(0, 10_000, "fresh")
        for steps in range(50, 10_001, 50):
            plain.stepped(steps, STATS if steps > 500 else {})
        plain.evaluated(EVAL)
        plain.note("done")
    lines = buf.getvalue().splitlines()
    beats = [line for line in lines if "env steps," in line]
    assert lines[0] == "training 0 -> 10000 env steps (fresh)" and len(beats) == 10
    assert beats[0].startswith("1000/10000 env steps, ") and "steps/s, ETA" in beats[0] and "crash 0.31" in beats[0]
    assert lines[-2:] == [eval_text(EVAL), "done"] and "\x1b" not in buf.getvalue()  # no live-display codes
