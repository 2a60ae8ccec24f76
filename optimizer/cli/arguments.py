"""Argument types and argument groups shared by the ``mcsynth`` verbs.

:mod:`optimizer.cli.main` builds the parser; the verbs configured by their own modules
(``compare``, ``moments``, ``sweep``) add the same arguments with the same rules from
here, so that a bad value reads the same under every verb (one line, exit status 2).
"""

from __future__ import annotations

import argparse


def _positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number, got {text!r}") from None
    if not value > 0 or value != value or value == float("inf"):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text}")
    return value


def _fraction(text: str) -> float:
    """A number in (0, 1], as an under-relaxation factor."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number, got {text!r}") from None
    if not 0.0 < value <= 1.0:
        raise argparse.ArgumentTypeError(f"must be in (0, 1], got {text}")
    return value


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a whole number, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {value}")
    return value



def _float_list(text: str) -> list[float]:
    try:
        values = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be numbers separated by commas, got {text!r}") from None
    if not values or any(v != v or abs(v) == float("inf") for v in values):
        raise argparse.ArgumentTypeError(f"must be finite numbers separated by commas, got {text!r}")
    return values



def add_figure_arguments(parser: argparse.ArgumentParser) -> None:
    """``--no-figures`` and ``--speed`` (the animation's playback speed)."""
    parser.add_argument("--no-figures", dest="figures", action="store_false",
                        help="write solution.json only: no figures, animation or report page")
    parser.add_argument("--speed", type=_positive, default=1.0, metavar="FACTOR",
                        help="playback speed of the animation as a multiple of real time (default 1)")
