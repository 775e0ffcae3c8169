"""docker-compose.yml, infra/Dockerfile and .dockerignore are consistent with what runs locally (no Docker here).

The compose file must parse, build from infra/Dockerfile, and run commands that exist in this
checkout; environment variables must be settings the package actually reads. The build context
leaves out virtual environments, runs, data and caches; the image holds configs/ and results/, the
CPU torch wheel with the project's pin, and a runs/ folder its user can write.
"""

from __future__ import annotations

import fnmatch
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import yaml

from alignadv.settings import Settings

ROOT = Path(__file__).resolve().parents[2]


def _compose() -> dict:  # type: ignore[type-arg]
    return yaml.safe_load((ROOT / "docker-compose.yml").read_text())


def test_compose_services_build_from_our_dockerfile() -> None:
    services = _compose()["services"]
    assert {"demo", "cli"} <= set(services)
    for name, svc in services.items():
        assert svc["build"]["dockerfile"] == "infra/Dockerfile", name
        assert (ROOT / svc["build"]["context"] / svc["build"]["dockerfile"]).is_file()


def test_compose_environment_names_real_settings() -> None:
    known = {f"ALIGNADV_{name.upper()}" for name in Settings.model_fields} | {"CI"}
    for name, svc in _compose()["services"].items():
        assert set(svc["environment"]) <= known, f"{name}: unknown variables {set(svc['environment']) - known}"


def test_compose_demo_entrypoint_is_importable_locally() -> None:
    entry = _compose()["services"]["demo"]["entrypoint"]
    assert entry[:2] == ["python", "-m"]
    out = subprocess.run([sys.executable, "-c", f"import importlib; importlib.import_module('{entry[2]}')"])
    assert out.returncode == 0


def test_dockerfile_copies_what_the_package_needs() -> None:
    text = (ROOT / "infra" / "Dockerfile").read_text()
    for needed in ("pyproject.toml", "alignadv", "proto", "torch==2.13.0", "ENTRYPOINT"):
        assert needed in text, needed
    assert "ALIGNADV_SCENARIONET_DIR" in text


# --------------------------------------------------------------------------------------------
# build context, image contents and the writable runs folder


def _dockerignore() -> list[str]:
    lines = (ROOT / ".dockerignore").read_text().splitlines()
    return [ln.strip() for ln in lines if ln.strip() and not ln.lstrip().startswith("#")]


def _ignored(path: str, patterns: list[str]) -> bool:
    """Docker's rule, as far as this repository needs it: the last matching pattern wins (`!` re-includes),
    and a pattern that matches a folder excludes everything below it."""
    parts = path.split("/")
    prefixes = ["/".join(parts[: i + 1]) for i in range(len(parts))]
    verdict = False
    for raw in patterns:
        negate, pattern = raw.startswith("!"), raw.lstrip("!").strip("/")
        anywhere = pattern.startswith("**/")  # `**/name` matches at any depth, a plain pattern from the root
        names = [p.rsplit("/", 1)[-1] for p in prefixes] if anywhere else []
        if any(fnmatch.fnmatchcase(p, pattern) for p in prefixes) or any(
            fnmatch.fnmatchcase(n, pattern[3:]) for n in names
        ):
            verdict = not negate
    return verdict


def _dockerfile_copies() -> list[str]:
    sources = []
    for line in (ROOT / "infra" / "Dockerfile").read_text().splitlines():
        if line.startswith("COPY "):
            sources += line.split()[1:-1]
    return sources


def test_dockerignore_keeps_environments_runs_and_data_out_of_the_build_context() -> None:
    patterns = _dockerignore()
    for path in (".venv/bin/python", "runs/x/metrics.json", "data/real/manifest.json", "mlruns/0/meta.yaml",
                 "benchmarks/.venv-metadrive/bin/python", "alignadv/__pycache__/x.pyc", ".git/HEAD"):  # fmt: skip
        assert _ignored(path, patterns), f".dockerignore lets {path} into the build context"


def test_dockerfile_copies_exist_and_are_not_ignored() -> None:
    patterns = _dockerignore()
    sources = _dockerfile_copies()
    assert {"configs", "results", "alignadv", "proto", "pyproject.toml"} <= set(sources)
    for src in sources:
        assert (ROOT / src).exists(), f"Dockerfile copies {src}, which does not exist"
        assert not _ignored(src, patterns), f"Dockerfile copies {src}, which .dockerignore excludes"
    for recorded in ("results/rl/log_replay/README.md", "configs/td3_log_replay.yaml"):
        assert (ROOT / recorded).is_file() and not _ignored(recorded, patterns), recorded


def test_dockerfile_installs_the_cpu_torch_wheel_with_the_project_pin_before_the_package() -> None:
    deps = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["dependencies"]
    (pin,) = [d.split("#")[0].strip() for d in deps if d.startswith("torch")]
    lines = (ROOT / "infra" / "Dockerfile").read_text().splitlines()
    torch_at = [i for i, ln in enumerate(lines) if ln.startswith("RUN pip install") and "torch" in ln]
    assert len(torch_at) == 1, "one torch install line"
    torch_line = lines[torch_at[0]]
    assert f'"{pin}"' in torch_line and "--index-url https://download.pytorch.org/whl/cpu" in torch_line
    package_at = next(i for i, ln in enumerate(lines) if ln.startswith('RUN pip install ".[dev]"'))
    assert torch_at[0] < package_at, "torch must be installed (CPU wheel) before the package pulls the default one"


def test_runs_folder_is_writable_by_the_container_user() -> None:
    text = (ROOT / "infra" / "Dockerfile").read_text()
    uid = re.search(r"useradd .*--uid (\d+) (\w+)", text)
    assert uid, "the image creates a non-root user"
    user_at, runs_env = text.index(f"USER {uid.group(2)}"), re.search(r"ALIGNADV_RUNS_DIR=(\S+)", text)
    assert runs_env and runs_env.group(1) == "/app/runs"
    chown = re.search(r"chown -R (\w+):\w+ ([^\n]*)", text)
    assert chown and chown.group(1) == uid.group(2) and "/app/runs" in chown.group(2)
    assert text.index(chown.group(0)) < user_at, "runs/ is chowned while still root"
    for name, svc in _compose()["services"].items():
        assert svc["user"] == f"${{HOST_UID:-{uid.group(1)}}}:${{HOST_GID:-{uid.group(1)}}}", name
        assert f"./runs:{svc['environment']['ALIGNADV_RUNS_DIR']}" in svc["volumes"], name
