"""Read a JSON file the operator gave, with one-line errors that say which file and what to do."""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

import numpy as np

from groundstation.errors import InputError


def read_json_file(path: Path, what: str, hint: str, error: type[InputError] = InputError) -> Any:
    """The parsed content of ``path``; ``error`` ("<what> not found" / "not valid JSON ... <hint>") otherwise."""
    if not path.exists():
        raise error(f"{what} not found: {path}; check the path")
    try:
        return json.loads(path.read_text())
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise error(f"{path} is not valid JSON ({exc}); {hint}") from exc


#: JSON nested deeper than this is refused before it is parsed (the parser would recurse into it).
MAX_JSON_DEPTH = 64
_STRING = re.compile(rb'"(?:[^"\\]|\\.)*"', re.DOTALL)


def json_depth(data: bytes) -> int:
    """How deeply ``data`` nests arrays and objects (strings skipped), counted without parsing it.

    >>> json_depth(b'{"a": [[1], "]]]"]}')
    3
    """
    marks = np.frombuffer(_STRING.sub(b'""', data), np.uint8)
    return int(np.cumsum(_STEP[marks], dtype=np.int64).max(initial=0))


_STEP = np.zeros(256, np.int8)
_STEP[[ord("["), ord("{")]] = 1
_STEP[[ord("]"), ord("}")]] = -1


def check_json_depth(data: bytes, label: str, max_depth: int = MAX_JSON_DEPTH,
                     error: type[InputError] = InputError) -> None:
    """``error`` when ``data`` nests deeper than ``max_depth`` (no JSON the service reads needs more)."""
    depth = json_depth(data)
    if depth > max_depth:
        raise error(f"{label} nests arrays / objects {depth} levels deep, more than the {max_depth} allowed; "
                    "send plain GeoJSON or request JSON")


def loads_bounded(data: bytes | str, label: str, max_depth: int = MAX_JSON_DEPTH,
                  error: type[InputError] = InputError) -> Any:
    """``json.loads`` after the depth check; ``error`` with the reason when it is not valid JSON."""
    raw = data.encode() if isinstance(data, str) else data
    check_json_depth(raw, label, max_depth, error)
    try:
        return json.loads(raw)
    except (UnicodeDecodeError, ValueError, RecursionError) as exc:
        raise error(f"{label} is not valid JSON ({exc})") from exc
