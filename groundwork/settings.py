"""Settings as users write them: a YAML mapping in a file, or ``KEY=VALUE`` pairs with JSON values."""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import yaml

from groundwork.errors import InvalidInput


def read_yaml_mapping(path: str | Path, flag: str = "--config", what: str = "settings") -> dict[str, Any]:
    """The mapping in the YAML file ``path``; ``flag`` names the option and ``what`` the
    mapping's content in error messages."""
    try:
        with open(path) as handle:
            data = yaml.safe_load(handle)
    except IsADirectoryError:
        raise InvalidInput(f"{flag} {path}: is a folder, not a YAML file") from None
    except OSError as error:
        raise InvalidInput(f"{flag} {path}: cannot read ({error.strerror})") from None
    except yaml.YAMLError as error:
        raise InvalidInput(f"{flag} {path}: not valid YAML ({str(error).splitlines()[0]})") from None
    if not isinstance(data, dict):
        raise InvalidInput(f"{flag} {path}: expected a mapping of {what}")
    return data


def parse_pairs(pairs: Sequence[str], flag: str, strings: bool = True) -> dict[str, Any]:
    """``KEY=VALUE`` pairs with JSON values; with ``strings``, a VALUE that is not JSON is
    taken as a plain string (``--set partition=groups``)."""
    settings: dict[str, Any] = {}
    for pair in pairs:
        key, sep, text = pair.partition("=")
        if not sep or not key:
            raise InvalidInput(f"{flag} expects KEY=VALUE, got {pair!r}")
        try:
            settings[key] = json.loads(text)
        except json.JSONDecodeError as error:
            if not strings:
                raise InvalidInput(f"{flag} {key}: value {text!r} is not valid JSON ({error.msg})") from None
            settings[key] = text
    return settings
