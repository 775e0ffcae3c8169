"""The restricted unpickler: allowed globals load, anything else is refused before it can run."""

from __future__ import annotations

import collections
import os
import pickle
import sys
import types
from pathlib import Path

import numpy as np
import pytest

from alignadv.errors import ScenarioFormatError, UnsafePickleError
from alignadv.scenario.unpickle import restricted_load, restricted_loads


class _Shell:
    """Unpickling this would run a shell command (the classic pickle exploit)."""

    def __init__(self, command: str) -> None:
        self.command = command

    def __reduce__(self) -> tuple[object, tuple[str]]:
        return (os.system, (self.command,))


def _write(path: Path, obj: object, protocol: int = 4) -> Path:
    path.write_bytes(pickle.dumps(obj, protocol=protocol))
    return path


@pytest.mark.parametrize("protocol", [0, 2, 4, 5])
def test_os_system_payload_is_refused_and_never_runs(tmp_path: Path, protocol: int) -> None:
    marker = tmp_path / "pwned"
    path = _write(tmp_path / "evil.pkl", {"tracks": _Shell(f"echo pwned > {marker}")}, protocol)
    with pytest.raises(UnsafePickleError) as info:
        restricted_load(path)
    assert not marker.exists()
    assert info.value.path == str(path)
    assert info.value.global_name in {"posix.system", "os.system", "nt.system"}
    assert str(path) in str(info.value)


@pytest.mark.parametrize(
    ("payload", "name"),
    [
        (b'cbuiltins\neval\n(S\'__import__("os").system("echo x")\'\ntR.', "builtins.eval"),
        (b"c__builtin__\nexec\n(S'x=1'\ntR.", "builtins.exec"),  # protocol 0 maps __builtin__ -> builtins
        (b"csubprocess\nPopen\n((S'echo'\nS'x'\nltR.", "subprocess.Popen"),
        (b"cbuiltins\ngetattr\n(cbuiltins\nlist\nS'append'\ntR.", "builtins.getattr"),
        (b"ccopyreg\n_reconstructor\n(cbuiltins\nobject\nNNtR.", "copyreg._reconstructor"),
    ],
)
def test_hand_crafted_globals_are_refused(tmp_path: Path, payload: bytes, name: str) -> None:
    path = tmp_path / "crafted.pkl"
    path.write_bytes(payload)
    with pytest.raises(UnsafePickleError) as info:
        restricted_load(path)
    assert info.value.global_name == name


def test_scenario_like_dict_round_trips(tmp_path: Path) -> None:
    counts = collections.defaultdict(int, {"VEHICLE": 3})
    obj = {
        "position": np.arange(12, dtype=np.float32).reshape(4, 3),
        "valid": np.array([True, False, True, True]),
        "codes": np.array([0, 4, 6], dtype=np.int64),
        "scalar": np.float64(1.5),
        "int_scalar": np.int32(7),
        "summary": counts,
        "ordered": collections.OrderedDict(a=1),
        "misc": (1, 2.5, "s", b"b", 1 + 2j, True, None, {1, 2}, frozenset({3}), [4]),
    }
    loaded = restricted_load(_write(tmp_path / "ok.pkl", obj))
    assert loaded.keys() == obj.keys()
    np.testing.assert_array_equal(loaded["position"], obj["position"])
    assert loaded["position"].dtype == np.float32
    assert loaded["valid"].dtype == bool
    assert loaded["scalar"] == 1.5 and loaded["int_scalar"] == 7
    assert isinstance(loaded["summary"], collections.defaultdict) and loaded["summary"]["VEHICLE"] == 3
    assert loaded["misc"] == obj["misc"]


def test_numpy_1_module_paths_load(tmp_path: Path) -> None:
    """Files written with numpy < 2 name `numpy.core.multiarray`; they must load under numpy 2."""
    arr = np.linspace(0, 1, 5)
    text = pickle.dumps(arr, protocol=3)  # protocol 3 names globals as text lines
    old = text.replace(b"numpy._core.multiarray", b"numpy.core.multiarray")
    assert old != text
    np.testing.assert_array_equal(restricted_loads(old), arr)


def test_metadrive_scenario_description_becomes_a_plain_dict(monkeypatch: pytest.MonkeyPatch) -> None:
    module = types.ModuleType("metadrive.scenario.scenario_description")

    class ScenarioDescription(dict):  # stands in for MetaDrive's dict subclass while pickling
        pass

    ScenarioDescription.__module__ = module.__name__
    ScenarioDescription.__qualname__ = "ScenarioDescription"
    module.ScenarioDescription = ScenarioDescription  # type: ignore[attr-defined]
    for name in ("metadrive", "metadrive.scenario", module.__name__):
        monkeypatch.setitem(sys.modules, name, module if name == module.__name__ else types.ModuleType(name))
    data = pickle.dumps(ScenarioDescription(id="x", length=3), protocol=4)
    monkeypatch.delitem(sys.modules, module.__name__)
    loaded = restricted_loads(data)
    assert type(loaded) is dict
    assert loaded == {"id": "x", "length": 3}


def test_truncated_file_is_a_format_error(tmp_path: Path) -> None:
    blob = pickle.dumps({"a": np.zeros(100)}, protocol=4)
    path = tmp_path / "cut.pkl"
    path.write_bytes(blob[: len(blob) // 2])
    with pytest.raises(ScenarioFormatError) as info:
        restricted_load(path)
    assert "corrupt pickle" in str(info.value)


def test_garbage_and_non_dict_and_missing_files(tmp_path: Path) -> None:
    (tmp_path / "junk.pkl").write_bytes(b"\x00not a pickle at all")
    with pytest.raises(ScenarioFormatError):
        restricted_load(tmp_path / "junk.pkl")
    with pytest.raises(ScenarioFormatError, match="top level is list"):
        restricted_load(_write(tmp_path / "list.pkl", [1, 2]))
    with pytest.raises(ScenarioFormatError, match="cannot read"):
        restricted_load(tmp_path / "absent.pkl")


@pytest.mark.realdata
def test_every_real_file_loads(real_files: list[Path]) -> None:
    for path in real_files:
        raw = restricted_load(path)
        assert {"id", "version", "length", "tracks", "dynamic_map_states", "map_features", "metadata"} <= raw.keys()
