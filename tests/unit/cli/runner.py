"""Run `alignadv ...` in-process through the real entry point and check the one-line error contract."""

from __future__ import annotations

import sys
from dataclasses import dataclass

import pytest

from alignadv import cli


@dataclass(frozen=True)
class Run:
    code: int
    stdout: str
    stderr: str

    def one_line_error(self, *fragments: str) -> str:
        """Assert: non-zero exit, stdout empty, stderr exactly one `error: ...` line holding `fragments`."""
        lines = self.stderr.strip().splitlines()
        assert self.code != 0, self.stderr
        assert len(lines) == 1 and lines[0].startswith("error: "), self.stderr
        assert "Traceback" not in self.stderr and self.stdout == ""
        for fragment in fragments:
            assert fragment in lines[0], lines[0]
        return lines[0]


def run(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], *args: str) -> Run:
    """`alignadv ARGS` through `alignadv.cli.main` (CI mode: no progress bars)."""
    monkeypatch.setattr(sys, "argv", ["alignadv", *args])
    monkeypatch.setenv("CI", "true")
    with pytest.raises(SystemExit) as info:
        cli.main()
    out, err = capsys.readouterr()
    code = info.value.code
    return Run(code if isinstance(code, int) else 1, out, err)
