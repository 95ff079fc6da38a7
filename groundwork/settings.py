"""Settings as users write them: a YAML mapping in a file, or ``KEY=VALUE`` pairs with JSON values."""

from __future__ import annotations

import json
import re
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


def quoted_words(text: str) -> str:
    """``[a, b2]`` -> ``["a", "b2"]``: the bare words of a would-be JSON value quoted (a hint)."""
    words = re.sub(r'(?<![\w"])([A-Za-z_][\w.\-]*)(?![\w"])', r'"\1"', text)
    return re.sub(r'"(true|false|null)"', r"\1", words)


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
            if not strings or text.lstrip()[:1] in ("[", "{", '"'):
                # a list or mapping with unquoted words in it is a mistake, not a plain string
                raise InvalidInput(
                    f"{flag} {key}: value {text} is not valid JSON ({error.msg}); quote the strings inside "
                    f"it, e.g. {key}='{quoted_words(text)}'"
                ) from None
            settings[key] = text
    return settings
