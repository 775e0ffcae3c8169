"""Project exception types: one class per failure kind, all deriving from `AlignADVError`.

Errors are part of the interface (STYLE habit 6): loaders and validators raise these, the CLI maps
them to a one-line message and a non-zero exit code, services map them to HTTP codes in one place.
Never raise a bare `ValueError` across a module boundary for bad *input*.
"""

from __future__ import annotations


class AlignADVError(Exception):
    """Base class of every error the project raises on purpose."""

    exit_code: int = 1


class ScenarioValidationError(AlignADVError):
    """A scenario (or variant) violates its contract; `field` names the offending field."""

    exit_code = 3

    def __init__(self, field: str, message: str) -> None:
        self.field = field
        super().__init__(f"{field}: {message}")


class UnsafePickleError(AlignADVError):
    """A pickle asked for a global outside the allow-list (e.g. `os.system`)."""

    exit_code = 4

    def __init__(self, path: str, global_name: str) -> None:
        self.path = path
        self.global_name = global_name
        super().__init__(f"{path}: refused to unpickle forbidden global '{global_name}'")


class ScenarioFormatError(AlignADVError):
    """A scenario file is readable but not in a format we understand (missing keys, bad shapes)."""

    exit_code = 5

    def __init__(self, path: str, message: str) -> None:
        self.path = path
        super().__init__(f"{path}: {message}")


class DatasetError(AlignADVError):
    """A dataset directory is missing, incomplete, or does not match its manifest."""

    exit_code = 6


class CodecError(AlignADVError):
    """Bytes could not be decoded into a core type (corrupt or wrong message)."""

    exit_code = 7


class SynthesisError(AlignADVError):
    """Procedural synthesis could not produce a valid scenario, or its configuration is invalid."""

    exit_code = 8


class PolicyBundleError(AlignADVError):
    """A policy bundle folder is missing files, has an unknown format, or does not match its weights."""

    exit_code = 9

    def __init__(self, path: str, message: str) -> None:
        self.path = path
        super().__init__(f"{path}: {message}")


class LimitExceededError(AlignADVError):
    """An input file asks for more than an import limit allows (size, agents, frames, allocation...).

    `path` names the file, `limit` the `ImportLimits` field, `value` what the file asked for.
    """

    exit_code = 10

    def __init__(self, path: str, what: str, value: int, limit: str, allowed: int) -> None:
        self.path, self.limit, self.value, self.allowed = path, limit, value, allowed
        super().__init__(f"{path}: {what} {value:,} exceeds the import limit {limit} = {allowed:,}")


class ConfigError(AlignADVError):
    """A job configuration file is unreadable or does not match its schema (unknown key, wrong type)."""

    exit_code = 11


class EnvUsageError(AlignADVError, ValueError):
    """A gymnasium environment was called the wrong way (bad action, option, mask; stepping a finished episode)."""

    exit_code = 12


class RunDirError(AlignADVError):
    """A training run folder cannot be used as asked (it already holds a run and --resume was not given)."""

    exit_code = 13


class GenerationError(AlignADVError, ValueError):
    """The adversarial generator cannot work on its input (no adversary candidate, K out of range, unknown
    mode or model file)."""

    exit_code = 14
