"""What `alignadv train` shows while it works: a live rich display, or plain lines.

`LiveProgress` (an interactive terminal): one bar of env steps with the rate (env steps/s over the
last 30 s), the time left, and under it the last evaluation (crash rate, RC, success on the eval
split) and the training envs' last 100 episodes (crash rate, RC); notes and each evaluation are
printed above the bar as they happen. `PlainProgress` (CI=true, --json, a pipe): a line per note
and evaluation and a heartbeat line every `HEARTBEAT` of the run, all on stderr, so stdout carries
only the result (exactly one JSON document with --json). Both implement `alignadv.rl.job.JobProgress`.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from types import TracebackType
from typing import Any

from rich.console import Console, Group
from rich.live import Live
from rich.progress import BarColumn, MofNCompleteColumn, Progress, ProgressColumn, Task, TextColumn, TimeRemainingColumn
from rich.text import Text

HEARTBEAT = 0.1
"""PlainProgress prints a progress line every this fraction of the run's steps."""


def eval_text(row: Mapping[str, Any]) -> str:
    """'eval @ N: crash 0.224 rc 0.944 reward 77.8 success 0.878'."""
    return (
        f"eval @ {row['env_steps']}: crash {row['crash_rate']:.3f} rc {row['rc']:.3f} "
        f"reward {row['reward']:.1f} success {row['success_rate']:.3f}"
    )


def train_text(stats: Mapping[str, float]) -> str:
    """'train (last 100 episodes): crash 0.31 rc 0.80', or '' before the first episode ends."""
    if not stats:
        return ""
    return f"train (last {int(stats['episodes'])} episodes): crash {stats['crash_rate']:.2f} rc {stats['rc']:.2f}"


class StepsPerSecond(ProgressColumn):
    """The task's recent rate in env steps/s."""

    def render(self, task: Task) -> Text:
        speed = task.finished_speed or task.speed
        return Text("    - steps/s" if speed is None else f"{speed:7.0f} steps/s", style="progress.data.speed")


class LiveProgress:
    """A live display on `console` (stderr) for the duration of a `with` block."""

    def __init__(self, console: Console) -> None:
        self.console = console
        self.bar = Progress(
            TextColumn("[bold]train"),
            BarColumn(),
            MofNCompleteColumn(),
            TextColumn("env steps"),
            StepsPerSecond(),
            TextColumn("ETA"),
            TimeRemainingColumn(),
            console=console,
            speed_estimate_period=30.0,
        )
        self.task = self.bar.add_task("train", total=None, start=False)
        self.status = Text("starting Ray, building the algorithm and its scenarios ...", style="dim")
        self.last_eval = ""
        self.live = Live(Group(self.bar, self.status), console=console, refresh_per_second=4, transient=False)

    def __enter__(self) -> LiveProgress:
        self.live.__enter__()
        return self

    def __exit__(self, kind: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None) -> None:
        self.live.__exit__(kind, exc, tb)

    def started(self, env_steps: int, total_steps: int, source: str) -> None:
        self.bar.reset(self.task, total=total_steps, completed=env_steps, start=True)
        self._status("")

    def stepped(self, env_steps: int, stats: Mapping[str, float]) -> None:
        self.bar.update(self.task, completed=env_steps)
        self._status(train_text(stats))

    def evaluated(self, row: Mapping[str, Any]) -> None:
        self.last_eval = f"last {eval_text(row)}"
        self.console.print(eval_text(row), highlight=False)
        self._status(None)

    def note(self, line: str) -> None:
        self.console.print(line, highlight=False, markup=False)

    def _status(self, train: str | None) -> None:
        if train is not None:
            self._train = train
        parts = [p for p in (self.last_eval, getattr(self, "_train", "")) if p]
        self.status.plain = "  |  ".join(parts) or "waiting for the first evaluation ..."


class PlainProgress:
    """Plain lines on `console` (stderr): notes, evaluations, a heartbeat every `HEARTBEAT` of the run."""

    def __init__(self, console: Console) -> None:
        self.console = console
        self.total, self.start_steps, self.next_beat = 0, 0, 0
        self.t0 = time.perf_counter()

    def __enter__(self) -> PlainProgress:
        return self

    def __exit__(self, kind: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None) -> None:
        return None

    def _line(self, text: str) -> None:
        self.console.print(text, highlight=False, markup=False, soft_wrap=True)

    def started(self, env_steps: int, total_steps: int, source: str) -> None:
        self.total, self.start_steps, self.t0 = total_steps, env_steps, time.perf_counter()
        self.next_beat = env_steps + max(1, int(total_steps * HEARTBEAT))
        self._line(f"training {env_steps} -> {total_steps} env steps ({source})")

    def stepped(self, env_steps: int, stats: Mapping[str, float]) -> None:
        if env_steps < self.next_beat:
            return
        self.next_beat = env_steps + max(1, int(self.total * HEARTBEAT))
        rate = (env_steps - self.start_steps) / max(time.perf_counter() - self.t0, 1e-9)
        eta = (self.total - env_steps) / rate if rate > 0 else float("inf")
        extra = train_text(stats)
        self._line(
            f"{env_steps}/{self.total} env steps, {rate:.0f} steps/s, ETA {eta:.0f} s" + (f"; {extra}" if extra else "")
        )

    def evaluated(self, row: Mapping[str, Any]) -> None:
        self._line(eval_text(row))

    def note(self, line: str) -> None:
        self._line(line)
