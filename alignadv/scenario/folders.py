"""Safe output folders: atomic writes, `--overwrite` that only replaces our own output, paths kept inside.

Every folder the project writes from a job (a dataset, a ScenarioNet export) is built under a
hidden sibling `.<name>.partial-<pid>` and renamed into place; replacing an existing folder moves
it to `.<name>.old-<pid>` first and deletes it only after the new one is in place. Rules:

- `check_target` runs before any long work: the target must not be a file, a symbolic link, the
  job's source or a folder containing (or inside) it; a non-empty target needs `overwrite`, and
  even then is replaced only when it is a complete folder of the same kind that this project
  wrote (`FolderKind.replace_problem`), so nothing we did not write is ever deleted.
- `clean_stale` runs at the start of every write: leftovers of killed runs are removed (an
  unfinished `.partial`, an `.old` whose replacement is in place) or restored (an `.old` whose
  replacement never arrived: the previous data comes back); folders of live processes are left
  alone and reported. Each action is returned as one line for the caller to print.
- `inside(base, name)` resolves an output file name and refuses one that would leave `base`.

This module knows nothing about what a folder holds beyond its `FolderKind`.
"""

from __future__ import annotations

import os
import re
import shutil
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Protocol, TypeVar

from alignadv.errors import DatasetError

T = TypeVar("T")
PARTIAL = "partial"
OLD = "old"
_TEMP = re.compile(r"\.(?P<name>.+)\.(?P<tag>partial|old)-(?P<pid>\d+)")


class FolderKind(Protocol):
    """What kind of folder a write produces: its name in messages and what makes it replaceable."""

    label: str

    def replace_problem(self, folder: Path) -> str | None:
        """None when `folder` is a complete folder of this kind (safe to replace), else why not."""

    def is_own_leftover(self, folder: Path) -> bool:
        """True when everything in `folder` is something a write of this kind creates."""


def temp_sibling(out: Path, tag: str, pid: int | None = None) -> Path:
    """The hidden sibling `.<name>.<tag>-<pid>` a write of `out` uses."""
    return out.parent / f".{out.name}.{tag}-{os.getpid() if pid is None else pid}"


def is_temp_folder(path: Path) -> bool:
    """True for the hidden `.X.partial-PID` / `.X.old-PID` folders of a (possibly killed) write."""
    return _TEMP.fullmatch(path.name) is not None


def inside(base: Path, name: str) -> Path:
    """`base / name` resolved; DatasetError when the result is not strictly inside `base`."""
    root = base.resolve()
    target = (root / name).resolve()
    if target == root or not target.is_relative_to(root):
        raise DatasetError(f"output name {name[:80]!r} would be written outside {base}")
    return target


def _same_or_related(out: Path, source: Path) -> str | None:
    out_r, src_r = out.resolve(), source.resolve()
    if out_r == src_r:
        return "is the source of this job"
    if src_r.is_relative_to(out_r):
        return f"contains the source of this job ({source})"
    if out_r.is_relative_to(src_r):
        return f"is inside the source of this job ({source})"
    return None


def check_target(out: Path, kind: FolderKind, *, overwrite: bool, sources: Sequence[Path] = ()) -> None:
    """Refuse (DatasetError, one line) a target the write must not touch; see the module docstring."""
    if out.is_symlink():
        raise DatasetError(f"{out} is a symbolic link; give the real folder")
    if out.exists() and not out.is_dir():
        raise DatasetError(f"{out} exists and is not a folder")
    for source in sources:
        why = _same_or_related(out, Path(source))
        if why:
            raise DatasetError(f"refusing to write {kind.label} {out}: it {why}")
    if not out.is_dir() or not any(out.iterdir()):
        return
    if not overwrite:
        raise DatasetError(f"{out} is not empty (pass --overwrite to replace a {kind.label} folder)")
    problem = kind.replace_problem(out)
    if problem:
        raise DatasetError(f"refusing to replace {out}: {problem}; only a complete {kind.label} is replaced")


def _alive(pid: int) -> bool:
    if pid == os.getpid():
        return False  # our own leftover from an earlier, failed write in this process
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def clean_stale(out: Path, kind: FolderKind) -> list[str]:
    """Remove or restore the leftovers of killed writes of `out`; returns one line per action."""
    notes: list[str] = []
    if not out.parent.is_dir():
        return notes
    for path in sorted(out.parent.iterdir()):
        match = _TEMP.fullmatch(path.name)
        if match is None or match["name"] != out.name or not path.is_dir() or path.is_symlink():
            continue
        if _alive(int(match["pid"])):
            notes.append(f"left {path} alone: process {match['pid']} is still writing {out}")
        elif not kind.is_own_leftover(path):
            notes.append(f"left {path} alone: it holds files a {kind.label} write does not create")
        elif match["tag"] == PARTIAL:
            shutil.rmtree(path)
            notes.append(f"removed {path}, the unfinished write of a killed run")
        elif out.exists():
            shutil.rmtree(path)
            notes.append(f"removed {path}, the previous {out} a killed run had already replaced")
        else:
            path.rename(out)
            notes.append(f"restored {out} from {path} (a killed run had moved it aside)")
    return notes


def write_atomically(out: Path, build: Callable[[Path], T]) -> T:
    """Run `build(tmp)` in a fresh hidden sibling folder, then swap it into place at `out`.

    On any error (or interrupt) the temporary folder is removed and `out` is left as it was.
    """
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = temp_sibling(out, PARTIAL)
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir()
    old = temp_sibling(out, OLD)
    try:
        result = build(tmp)
        if out.exists():
            out.rename(old)
        tmp.rename(out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        if old.exists() and not out.exists():
            old.rename(out)  # the swap failed half-way: put the previous folder back
        raise
    shutil.rmtree(old, ignore_errors=True)
    return result
