"""Argument types and checks shared by the subcommands, and the CLI's naming convention.

Option names (one convention for every command; the older spellings stay as aliases):

* a quantity ends in its unit: ``-m``, ``-mps``, ``-deg``, ``-s``, ``-min``, ``-kg``, ``-pct``,
  ``-kg-per-ha`` (``--spray-height-m``, ``--duration-s``, ``--application-rate-kg-per-ha``);
* a horizontal vector is ``EAST,NORTH`` in m/s, the way it moves (``--wind-mps``, ``--current-mps``,
  ``--drift-mps``);
* a position is ``LAT,LON`` in degrees; the UAV's launch point is ``--uav-home``, the ASV's
  ``--asv-start``.

Values may start with a minus sign as written (``--pose -33.85,151.21,60,0,0,0``,
``--drift-mps -0.05,0.02``): see :func:`accept_negative_values`.

This module imports only the standard library, so ``groundstation --help`` stays cheap.
"""

from __future__ import annotations

import argparse
import math
import os
import re
from pathlib import Path

#: What a value starting with "-" looks like when it is numbers, not an option: "-3", "-.5", "-33.85,151.2",
#: "-1e-3,2". No option of this CLI starts with a dash and a digit, so nothing is lost.
NEGATIVE_VALUES = re.compile(r"^-\.?\d[\d.,eE+_-]*$")


def accept_negative_values(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Let ``parser`` take ``-33.85,151.21`` as an option's value.

    argparse decides that a word is an option, before any ``type=`` sees it, with one regular
    expression that knows single negative numbers only ("-3", "-0.5"); a list such as
    "-8.7,41.1" is taken for an unknown option and the option before it "expected one
    argument". The parser's expression is widened to lists of numbers (argparse's own
    ``_negative_number_matcher`` attribute, present in every Python 3 release).
    """
    parser._negative_number_matcher = NEGATIVE_VALUES  # type: ignore[attr-defined]
    return parser


def numbers(text: str, count: int, form: str, example: str) -> tuple[float, ...]:
    """``count`` finite comma-separated floats, or an argparse error that shows ``form``."""
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"{text!r} is not {form} (e.g. {example})") from exc
    if len(values) != count:
        raise argparse.ArgumentTypeError(f"{text!r}: give {count} numbers {form} (e.g. {example})")
    if not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"{text!r}: values must be finite")
    return values


def number_pair(text: str) -> tuple[float, float]:
    """``"A,B"`` -> two finite floats (argparse ``type=``), or an error that shows the form."""
    a, b = numbers(text, 2, "two numbers A,B", "41.1790,-8.7150 or 0.1,-0.05")
    return a, b


def latlon(text: str) -> tuple[float, float]:
    """``"LAT,LON"`` in degrees (argparse ``type=``), in range."""
    lat, lon = numbers(text, 2, "LAT,LON in degrees", "41.1775,-8.7150")
    if not (abs(lat) < 90 and abs(lon) <= 180):
        raise argparse.ArgumentTypeError(f"{text!r} is out of range; give LAT,LON in degrees (|LAT| < 90, "
                                         "|LON| <= 180)")
    return lat, lon


def output_folder(path: Path, option: str = "--out") -> Path:
    """Create the output folder ``path`` (and its parents) or say in one line why it cannot be.

    Called before any long work, so a bad ``--out`` fails at once, not after planning or a whole video.
    """
    from groundstation.errors import InputError

    if path.exists() and not path.is_dir():
        raise InputError(f"{option} {path} is a file, not a folder; give a folder (it is created if missing)")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"{option} {path}: cannot create the folder ({exc.strerror or exc}); "
                         "give a folder you can write to") from exc
    if not os.access(path, os.W_OK | os.X_OK):
        raise InputError(f"{option} {path}: the folder is not writable; give a folder you can write to")
    return path


def write_error(path: Path, exc: OSError) -> Exception:
    """An OSError while writing an output file, as one line for the operator."""
    from groundstation.errors import InputError

    return InputError(f"cannot write {path}: {exc.strerror or exc}; give another --out folder")
