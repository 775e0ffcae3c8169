"""docker-compose.yml, infra/Dockerfile and .dockerignore are consistent with what runs locally (no Docker here).

The compose file must parse and declare the closed loop's services (redis, mlflow, evaluator, generator,
predictor, coordinator, learner) besides demo and cli; everything but redis builds from infra/Dockerfile; each
`python -m services.X` command is the launcher's (`SERVICE_COMMANDS[X]`: same module, same flags) and the
service's own CLI accepts it; environment variables are ones the code reads; every long-running service has a
health check and every dependency waits for one. There is no `docker compose config` here and no compose-spec
JSON schema in an installed package, so the structure is checked by hand (top-level and service keys, named
volumes, profiles, ports). The build context leaves out virtual environments, runs, data and caches; the image
holds services/, configs/ and results/, the CPU torch wheel with the project's pin, and a runs/ folder its user
can write. infra/healthcheck.py (the heartbeat check) runs against a real Redis.
"""

from __future__ import annotations

import fnmatch
import importlib.util
import re
import shlex
import subprocess
import sys
import tomllib
import uuid
from pathlib import Path
from typing import Any

import yaml

from alignadv.cli.launcher import SERVICE_COMMANDS
from alignadv.settings import Settings
from services.common.heartbeat import beat
from services.common.settings import ServiceSettings
from services.evaluator.settings import EvaluatorSettings

ROOT = Path(__file__).resolve().parents[2]
ONE_SHOT = {"demo", "cli"}
"""Services run with `docker compose run --rm` (no health check; under a profile, so `up` leaves them out)."""
HEARTBEAT = {"evaluator", "coordinator", "learner"}
"""Services without a port: healthy while their heartbeat key is in Redis (infra/healthcheck.py)."""


def _compose() -> dict[str, Any]:
    return yaml.safe_load((ROOT / "docker-compose.yml").read_text())


def _services() -> dict[str, dict[str, Any]]:
    return _compose()["services"]


def _interpolate(value: str) -> str:
    """Compose's interpolation with an empty shell: `${VAR:-default}` -> default, `${VAR}` -> '', `$$` -> `$`."""
    value = value.replace("$$", "\0")
    value = re.sub(r"\$\{(\w+)(?::?-([^}]*))?\}", lambda m: m.group(2) or "", value)
    return value.replace("\0", "$")


def _argv(svc: dict[str, Any]) -> list[str]:
    """What the container runs (entrypoint + command, interpolated), with `sh -c 'exec ...'` unwrapped."""
    argv = [_interpolate(str(a)) for a in (svc.get("entrypoint") or []) + (svc.get("command") or [])]
    if argv[:2] == ["sh", "-c"]:
        argv = shlex.split(argv[2])
        argv = argv[1:] if argv[0] == "exec" else argv
    return argv


def _service_module(argv: list[str]) -> str | None:
    return argv[2] if argv[:2] == ["python", "-m"] and argv[2].startswith("services.") else None


def _flag_values(argv: list[str]) -> dict[str, list[str]]:
    out: dict[str, list[str]] = {}
    for i, token in enumerate(argv):
        if token.startswith("--"):
            flag, _, inline = token.partition("=")
            value = inline or (argv[i + 1] if i + 1 < len(argv) and not argv[i + 1].startswith("--") else "")
            out.setdefault(flag, []).append(value)
    return out


def _loop_services() -> dict[str, list[str]]:
    """Compose service -> argv, for the services that run `python -m services.X`."""
    return {name: _argv(svc) for name, svc in _services().items() if _service_module(_argv(svc))}


# --------------------------------------------------------------------------------------------
# structure (by hand: no `docker compose config`, no offline compose-spec schema)

TOP_LEVEL = {"name", "services", "volumes", "networks", "configs", "secrets"}
SERVICE_KEYS = {"build", "image", "user", "environment", "volumes", "entrypoint", "command", "profiles", "ports",
                "healthcheck", "depends_on", "deploy", "restart", "shm_size"}  # fmt: skip
HEALTH_KEYS = {"test", "interval", "timeout", "retries", "start_period"}


def test_compose_structure() -> None:
    doc = _compose()
    assert doc["name"] == "alignadv"
    assert {k for k in doc if not k.startswith("x-")} <= TOP_LEVEL
    declared = set(doc.get("volumes") or {})
    for name, svc in doc["services"].items():
        assert set(svc) <= SERVICE_KEYS, f"{name}: unexpected keys {set(svc) - SERVICE_KEYS}"
        assert "container_name" not in svc, name  # would forbid --scale
        for key in ("entrypoint", "command", "profiles", "volumes", "ports"):
            assert isinstance(svc.get(key, []), list), f"{name}.{key} must be a list"
        assert isinstance(svc.get("environment", {}), dict), name
        for vol in svc.get("volumes", []):
            source = vol.split(":", 1)[0]
            if not source.startswith((".", "/", "$")):
                assert source in declared, f"{name}: named volume {source} not declared at the top level"
        if "healthcheck" in svc:
            assert set(svc["healthcheck"]) <= HEALTH_KEYS, name
            assert svc["healthcheck"]["test"][0] in {"CMD", "CMD-SHELL"}, name
        for port in svc.get("ports", []):
            assert _interpolate(port).startswith("127.0.0.1:"), f"{name}: {port} is published beyond loopback"


def test_compose_declares_the_launchers_services() -> None:
    services = _services()
    assert {"demo", "cli", "redis", "mlflow"} | set(SERVICE_COMMANDS) <= set(services)
    for name in ONE_SHOT:  # `docker compose up` starts the loop; `docker compose run --rm demo` still works
        assert services[name].get("profiles"), f"{name} is one-shot: it belongs under a profile"
    for name in set(services) - ONE_SHOT:
        assert not services[name].get("profiles"), f"{name} must start with a plain `docker compose up`"


def test_compose_services_build_from_our_dockerfile() -> None:
    for name, svc in _services().items():
        if name == "redis":
            continue
        assert svc["build"]["dockerfile"] == "infra/Dockerfile", name
        assert (ROOT / svc["build"]["context"] / svc["build"]["dockerfile"]).is_file()
        assert svc["image"] == "alignadv:latest", name


def test_compose_redis_is_persistent_and_healthy() -> None:
    redis_svc = _services()["redis"]
    assert redis_svc["image"].startswith("redis:") and "build" not in redis_svc
    argv = redis_svc["command"]
    assert argv[0] == "redis-server"
    flags = _flag_values(argv)
    assert flags["--appendonly"] == ["yes"] and flags["--appendfsync"] == ["always"]
    assert any(v.split(":")[0] in _compose()["volumes"] and v.endswith(":/data") for v in redis_svc["volumes"])
    assert "redis-cli ping" in " ".join(redis_svc["healthcheck"]["test"])


# --------------------------------------------------------------------------------------------
# commands: the launcher's, accepted by each service's CLI


def test_compose_commands_are_the_launchers() -> None:
    loop = _loop_services()
    assert set(loop) == set(SERVICE_COMMANDS), "one compose service per launcher service, named the same"
    for name, argv in loop.items():
        module, flags = SERVICE_COMMANDS[name]
        assert _service_module(argv) == module, name
        assert set(_flag_values(argv)) == set(flags), f"{name}: flags {set(_flag_values(argv))} != launcher {flags}"
        values = _flag_values(argv)
        assert values.get("--host", ["0.0.0.0"]) == ["0.0.0.0"], f"{name} must bind all interfaces in a container"


def test_compose_urls_name_compose_services_and_their_ports() -> None:
    services = _services()
    urls = [v for argv in _loop_services().values() for f, vs in _flag_values(argv).items() if f.endswith("-url")
            for v in vs]  # fmt: skip
    urls += [v for svc in services.values() for k, v in (svc.get("environment") or {}).items() if k.endswith("_URL")
             and k != "REDIS_URL" and v]  # fmt: skip
    assert urls
    for url in urls:
        host, port = re.fullmatch(r"http://([\w-]+):(\d+)/?", _interpolate(url)).groups()  # type: ignore[union-attr]
        assert host in services, url
        served = _flag_values(_argv(services[host])).get("--port", [""])[0]
        assert served == port, f"{url}: {host} listens on {served}"


def _helps() -> dict[str, subprocess.CompletedProcess[str]]:
    """Each service's `--help` after the compose flags (parsed in order: an unknown flag or bad choice fails),
    the five started at once (each imports its service, seconds apiece)."""
    loop = _loop_services()
    procs = {}
    for name, argv in loop.items():
        args = [a.replace("$HOSTNAME", "evaluator-test") for a in argv[3:]]
        procs[name] = subprocess.Popen([sys.executable, "-m", argv[2], *args, "--help"], cwd=ROOT, text=True,
                                       stdout=subprocess.PIPE, stderr=subprocess.STDOUT)  # fmt: skip
    return {name: subprocess.CompletedProcess(p.args, p.wait(180), p.communicate()[0], "") for name, p in procs.items()}


def test_compose_flags_are_accepted_by_each_services_cli() -> None:
    helps = _helps()
    for name, argv in _loop_services().items():
        out = helps[name]
        assert out.returncode == 0, f"{name}: `python -m {argv[2]} ... --help` failed:\n{out.stdout[-2000:]}"
        for flag in _flag_values(argv):
            assert re.search(rf"(?<![\w-]){re.escape(flag)}(?![\w-])", out.stdout), f"{name}: {flag} not in --help"
        checked = _heartbeat_args(_services()[name])
        if checked and "--name" not in _flag_values(argv):  # the health check's name is the service's default
            assert f"default: {checked[1]}" in " ".join(out.stdout.split()), f"{name}: {checked}"


# --------------------------------------------------------------------------------------------
# environment, health, dependencies

READ_OUTSIDE_SETTINGS = {"REDIS_URL", "MLFLOW_TRACKING_URI", "ALIGNADV_GENERATOR_URL", "ALIGNADV_PREDICTOR_URL",
                         "ALIGNADV_LIBRARY_PREFIX", "HOSTNAME", "CI"}  # fmt: skip
"""Typer envvars of the coordinator and learner, the evaluator's prefix, the container's own HOSTNAME."""


def _settings_names() -> set[str]:
    names = set()
    for cls in (Settings, ServiceSettings, EvaluatorSettings):
        prefix = cls.model_config.get("env_prefix", "")
        for field_name, info in cls.model_fields.items():
            alias = info.validation_alias
            names |= set(getattr(alias, "choices", [])) if alias is not None else {f"{prefix}{field_name}".upper()}
    return names


def test_compose_environment_names_real_settings() -> None:
    known = _settings_names() | READ_OUTSIDE_SETTINGS
    sources = "\n".join(p.read_text() for d in ("services", "alignadv") for p in (ROOT / d).rglob("*.py"))
    for name, svc in _services().items():
        env = set(svc.get("environment") or {})
        assert env <= known, f"{name}: unknown variables {env - known}"
        for var in env - _settings_names() - {"HOSTNAME", "CI"}:
            assert f'"{var}"' in sources, f"{name}: no code reads {var}"


def test_compose_loop_services_share_the_launchers_environment() -> None:
    for name in SERVICE_COMMANDS:
        env = _services()[name]["environment"]
        for var in ("REDIS_URL", "ALIGNADV_LIBRARY_PREFIX", "MLFLOW_TRACKING_URI", "ALIGNADV_GENERATOR_URL",
                    "ALIGNADV_PREDICTOR_URL", "ALIGNADV_API_TOKEN"):  # fmt: skip
            assert var in env, f"{name} lacks {var}"
        assert env["ALIGNADV_API_TOKEN"] is None, "the token passes through from the shell, never a value in the file"
        assert _interpolate(env["REDIS_URL"]) == "redis://redis:6379/0"


def _heartbeat_args(svc: dict[str, Any]) -> tuple[str, str] | None:
    """(service, name) that the health check's `python infra/healthcheck.py SERVICE NAME` looks for."""
    test = svc.get("healthcheck", {}).get("test", [])
    argv = shlex.split(_interpolate(test[1])) if test[:1] == ["CMD-SHELL"] else test[1:]
    if "infra/healthcheck.py" not in argv:
        return None
    service, name = argv[argv.index("infra/healthcheck.py") + 1 :]
    return service, name


def test_every_long_running_service_has_a_healthcheck() -> None:
    for name, svc in _services().items():
        if name in ONE_SHOT:
            continue
        assert "healthcheck" in svc, name
        test = " ".join(svc["healthcheck"]["test"])
        if name in HEARTBEAT:
            service, beat_name = _heartbeat_args(svc) or ("", "")
            assert service == name, f"{name}: checks the heartbeat of {service!r}"
            assert _flag_values(_argv(svc)).get("--name", [beat_name]) == [beat_name], f"{name}: not its --name"
        elif name in {"generator", "predictor"}:
            port = _flag_values(_argv(svc))["--port"][0]
            assert f"urllib.request.urlopen('http://127.0.0.1:{port}/readyz'" in test, name
        elif name == "mlflow":
            assert "urllib.request.urlopen('http://127.0.0.1:5000/health'" in test


def test_depends_on_targets_exist_and_wait_for_health() -> None:
    services = _services()
    for name, svc in services.items():
        for target, cond in (svc.get("depends_on") or {}).items():
            assert target in services and target != name, f"{name} depends on {target}"
            assert cond == {"condition": "service_healthy"}, f"{name} -> {target}"
            assert "healthcheck" in services[target], f"{name} waits for {target}, which has no health check"
    # the launcher's start order: evaluators before the generator, the predictor before the coordinator, ...
    expect = {"evaluator": {"redis"}, "generator": {"redis", "evaluator"}, "predictor": {"redis"},
              "coordinator": {"redis", "mlflow", "predictor"},
              "learner": {"redis", "mlflow", "generator", "coordinator"}}  # fmt: skip
    for name, targets in expect.items():
        assert set(services[name]["depends_on"]) == targets, name


def test_evaluator_scales_out() -> None:
    evaluator = _services()["evaluator"]
    assert "ports" not in evaluator, "a published port would forbid --scale"
    assert int(_interpolate(str(evaluator["deploy"]["replicas"]))) >= 1
    assert _flag_values(_argv(evaluator))["--name"] == ["$HOSTNAME"], "one unique consumer name per container"


def test_mlflow_server_admits_the_compose_hosts_and_serves_artifacts() -> None:
    from mlflow.server.security_utils import is_allowed_host_header

    mlflow = _services()["mlflow"]
    argv = _argv(mlflow)
    assert argv[:2] == ["mlflow", "server"]
    flags = _flag_values(argv)
    assert flags["--backend-store-uri"][0].startswith("sqlite:////var/lib/mlflow/")
    assert flags["--artifacts-destination"][0].startswith("/var/lib/mlflow/") and "--serve-artifacts" in flags
    assert "--default-artifact-root" not in flags, "a local artifact root would make clients write into their own fs"
    assert flags["--host"] == ["0.0.0.0"] and flags["--port"] == ["5000"]
    assert any(v.startswith("mlflow:") and v.endswith(":/var/lib/mlflow") for v in mlflow["volumes"])
    hosts = flags["--allowed-hosts"][0].split(",")
    tracking = _interpolate(_services()["learner"]["environment"]["MLFLOW_TRACKING_URI"]).removeprefix("http://")
    for host in (tracking, "localhost:5000", "127.0.0.1:5000"):
        assert is_allowed_host_header(hosts, host), host
    assert not is_allowed_host_header(hosts, "example.com")
    assert "user" not in mlflow, "the image's user owns /var/lib/mlflow (the named volume's first owner)"
    assert "/var/lib/mlflow" in (ROOT / "infra" / "Dockerfile").read_text()


def test_compose_demo_entrypoint_is_importable_locally() -> None:
    entry = _services()["demo"]["entrypoint"]
    assert entry[:2] == ["python", "-m"]
    out = subprocess.run([sys.executable, "-c", f"import importlib; importlib.import_module('{entry[2]}')"])
    assert out.returncode == 0


# --------------------------------------------------------------------------------------------
# the heartbeat health check, against a real Redis


def _healthcheck_module() -> Any:
    spec = importlib.util.spec_from_file_location("infra_healthcheck", ROOT / "infra" / "healthcheck.py")
    assert spec and spec.loader
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_healthcheck_follows_the_heartbeat(redis_server, monkeypatch, capsys) -> None:  # type: ignore[no-untyped-def]
    import redis

    check = _healthcheck_module()
    prefix = f"infra-{uuid.uuid4().hex[:8]}:"
    monkeypatch.setenv("REDIS_URL", redis_server.url)
    monkeypatch.setenv("ALIGNADV_LIBRARY_PREFIX", prefix)
    assert check.main(["coordinator", "coordinator-0"]) == 1
    assert f"no heartbeat {prefix}heartbeat:coordinator:coordinator-0" in capsys.readouterr().out
    client = redis.Redis.from_url(redis_server.url)
    beat(client, prefix, "coordinator", "coordinator-0")
    assert check.main(["coordinator", "coordinator-0"]) == 0
    beat(client, prefix, "evaluator", "a1b2c3")
    assert check.main(["evaluator", "a1b2c3"]) == 0
    assert check.main(["evaluator", "other"]) == 1
    assert check.main(["coordinator", "a1b2c3"]) == 1


def test_healthcheck_fails_in_one_line_when_redis_is_down(monkeypatch, capsys) -> None:  # type: ignore[no-untyped-def]
    from alignadv.curriculum.redis_server import free_port

    monkeypatch.setenv("REDIS_URL", f"redis://:secret@127.0.0.1:{free_port()}/0")
    assert _healthcheck_module().main(["learner", "learner-0"]) == 1
    out = capsys.readouterr().out
    assert out.startswith("unhealthy: Redis unavailable") and "secret" not in out and len(out.splitlines()) == 1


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


def test_dockerfile_copies_what_the_package_needs() -> None:
    text = (ROOT / "infra" / "Dockerfile").read_text()
    for needed in ("pyproject.toml", "alignadv", "proto", "torch==2.13.0", "ENTRYPOINT"):
        assert needed in text, needed
    assert "ALIGNADV_SCENARIONET_DIR" in text
    lines = text.splitlines()
    install_at = next(i for i, ln in enumerate(lines) if ln.startswith('RUN pip install ".[dev]"'))
    assert "COPY services ./services" in lines[:install_at], "services/ is copied before the package is installed"
    assert "services*" in tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"][
        "find"]["include"]  # fmt: skip


def test_dockerfile_exposes_the_published_ports() -> None:
    (exposed,) = [ln.split()[1:] for ln in (ROOT / "infra" / "Dockerfile").read_text().splitlines()
                  if ln.startswith("EXPOSE ")]  # fmt: skip
    for name, svc in _services().items():
        if name != "redis":
            for port in svc.get("ports", []):
                assert _interpolate(port).rsplit(":", 1)[-1] in exposed, f"{name}: {port}"


def test_dockerignore_keeps_environments_runs_and_data_out_of_the_build_context() -> None:
    patterns = _dockerignore()
    for path in (".venv/bin/python", "runs/x/metrics.json", "data/real/manifest.json", "mlruns/0/meta.yaml",
                 "benchmarks/.venv-metadrive/bin/python", "alignadv/__pycache__/x.pyc", ".git/HEAD",
                 ".env"):  # fmt: skip  # compose's .env may hold REDIS_URL with a password
        assert _ignored(path, patterns), f".dockerignore lets {path} into the build context"


def test_dockerfile_copies_exist_and_are_not_ignored() -> None:
    patterns = _dockerignore()
    sources = _dockerfile_copies()
    assert {"configs", "results", "alignadv", "proto", "services", "infra/healthcheck.py", "pyproject.toml"} <= set(
        sources
    )
    for src in sources:
        assert (ROOT / src).exists(), f"Dockerfile copies {src}, which does not exist"
        assert not _ignored(src, patterns), f"Dockerfile copies {src}, which .dockerignore excludes"
    # recorded results, the learner's config, the generator's default model
    for recorded in ("results/rl/log_replay/README.md", "configs/td3_log_replay.yaml",
                     "results/generation/finetuned/finetuned.pt"):  # fmt: skip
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
    for name, svc in _services().items():
        if name in {"redis", "mlflow"}:  # their own named volumes
            continue
        assert svc["user"] == f"${{HOST_UID:-{uid.group(1)}}}:${{HOST_GID:-{uid.group(1)}}}", name
        assert f"./runs:{svc['environment']['ALIGNADV_RUNS_DIR']}" in svc["volumes"], name
    for name in ("coordinator", "learner"):  # their run dirs are under the bind-mounted runs folder
        (run_dir,) = _flag_values(_argv(_services()[name]))["--run-dir"]
        assert run_dir.startswith("/app/runs/"), name


def test_health_check_scripts_are_copied_into_the_image() -> None:
    copied = _dockerfile_copies()
    scripts = {t for svc in _services().values() for t in svc.get("healthcheck", {}).get("test", [])
               if t.startswith("infra/")}  # fmt: skip
    assert scripts == {"infra/healthcheck.py"}
    assert scripts <= set(copied)
