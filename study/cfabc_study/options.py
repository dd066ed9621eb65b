"""Argument types shared by the command-line parsers of the package."""

from __future__ import annotations

import argparse
import math


def positive(text: str) -> float:
    """A positive finite number."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: '{text}'") from None
    if not (v > 0 and math.isfinite(v)):
        raise argparse.ArgumentTypeError(f"must be positive: '{text}'")
    return v


def fmi_version(text: str) -> int:
    """2 or 3 (also written 2.0 or 3.0): the FMI version of the FMU pair."""
    v = {"2": 2, "2.0": 2, "3": 3, "3.0": 3}.get(text.strip())
    if v is None:
        raise argparse.ArgumentTypeError(f"invalid FMI version '{text}' (choose 2 or 3)")
    return v


FMI_HELP = ("FMI version of the FMU pair: 2 (the FMUs in --dist) or 3 (those in --dist/fmi3); "
            "each FMU's own modelDescription.xml decides how it is driven (default: 2)")


def positive_int(text: str) -> int:
    """A whole number of at least 1."""
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: '{text}'") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1: '{text}'")
    return v
