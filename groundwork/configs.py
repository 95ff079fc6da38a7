"""Building frozen config dataclasses from user overrides, with one clear error per mistake.

Every config in the project is a frozen dataclass whose defaults are the paper's
settings; users only override fields.  The helpers here turn a mapping of overrides
into a validated config and give the field checks each ``validate()`` is made of.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any, TypeVar

from groundwork.errors import InvalidInput

C = TypeVar("C")


def config_from_overrides(cls: type[C], overrides: Mapping[str, Any], owner: str) -> C:
    """``cls(**overrides)`` after checking every key is a field; then ``validate()``.

    ``owner`` names the thing being configured in error messages (``"hallway"``).
    """
    if not isinstance(overrides, Mapping):
        raise InvalidInput(f"{owner}: expected a mapping of settings, got {overrides!r}")
    names = [f.name for f in dataclasses.fields(cls)]
    unknown = sorted(set(overrides) - set(names))
    if unknown:
        raise InvalidInput(f"{owner}: unknown setting {unknown[0]!r}; valid settings are {', '.join(names)}")
    # ``--set graph=true`` parses as JSON true; to a text field it is the word the user typed
    text_fields = {f.name for f in dataclasses.fields(cls) if f.type in ("str", "str | None")}
    overrides = {
        k: (str(v).lower() if isinstance(v, bool) and k in text_fields else v) for k, v in overrides.items()
    }
    config = cls(**overrides)
    config.validate()
    return config


def config_from_fields(cls: type[C], source: Any, **values: Any) -> C:
    """``cls`` built from the fields of ``source`` that it shares by name, and ``values``: a
    narrow config (a learner's) taken from a wide one (a training run's)."""
    names = [f.name for f in dataclasses.fields(cls) if f.name not in values]
    return cls(**{name: getattr(source, name) for name in names}, **values)


def lookup(registry: Mapping[str, Any], name: str, kind: str) -> Any:
    """``registry[name]``; an unknown name is an error listing the valid ones."""
    try:
        return registry[name]
    except (KeyError, TypeError):
        raise InvalidInput(f"unknown {kind} {name!r}; valid {kind}s are {', '.join(registry)}") from None


def positive_int(owner: str, key: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value <= 0:
        raise InvalidInput(f"{owner}: {key} must be a positive integer, got {value!r}")
    return value


def nonnegative_int(owner: str, key: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 0:
        raise InvalidInput(f"{owner}: {key} must be a non-negative integer, got {value!r}")
    return value


def positive_float(owner: str, key: str, value: Any) -> float:
    if not is_real(value) or not value > 0 or not math.isfinite(value):
        raise InvalidInput(f"{owner}: {key} must be a positive number, got {value!r}")
    return float(value)


def nonnegative_float(owner: str, key: str, value: Any) -> float:
    if not is_real(value) or not value >= 0 or not math.isfinite(value):
        raise InvalidInput(f"{owner}: {key} must be a non-negative number, got {value!r}")
    return float(value)


def is_real(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)
