"""Argument types shared by the subcommands."""

from __future__ import annotations

import argparse
import math


def number_pair(text: str) -> tuple[float, float]:
    """``"A,B"`` -> two finite floats (argparse ``type=``), or an error that shows the form."""
    try:
        a, b = (float(v) for v in text.split(","))
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"{text!r} is not two numbers A,B (e.g. 41.1790,-8.7150 or 0.1,-0.05)") from exc
    if not (math.isfinite(a) and math.isfinite(b)):
        raise argparse.ArgumentTypeError(f"{text!r}: values must be finite")
    return a, b
