"""The values of command-line arguments (``nhpark``, ``experiments.cli``): numbers, starts and
``key=value`` settings, and the error that bad ones raise (printed as one line, exit status 2).
Its own module so that the subcommands defined elsewhere (``experiments.sweep``) parse their
arguments as ``nhpark run`` does without importing the command line."""

from __future__ import annotations

import math
from typing import Any, Sequence

__all__ = ["UsageError", "parse_params", "parse_x0"]


class UsageError(Exception):
    """Bad arguments: printed as ``nhpark: error: ...`` with exit status 2."""


def parse_x0(text: str) -> list[float]:
    """``"0,0.5,-1"`` -> ``[0.0, 0.5, -1.0]`` (``pi`` and ``-pi/2``-style fractions allowed)."""
    values = []
    for item in text.split(","):
        item = item.strip()
        try:
            values.append(_number(item))
        except ValueError:
            raise UsageError(f"--x0: {item!r} is not a number (give comma-separated numbers, "
                             f"e.g. --x0=0,0,0.5,0)") from None
    return values


def _number(item: str) -> float:
    sign = -1.0 if item.startswith("-") else 1.0
    body = item.lstrip("+-")
    if body.startswith("pi"):
        rest = body[2:]
        value = math.pi
        if rest.startswith("/") and rest[1:]:
            value /= float(rest[1:])
        elif rest:
            raise ValueError(item)
        return sign * value
    return float(item)


def _scalar(text: str) -> Any:
    if "," in text:
        # one value per input (e.g. bounds=0.4,1): a tuple when every part is a number
        parts = [_scalar(part.strip()) for part in text.split(",")]
        if all(isinstance(p, (int, float)) and not isinstance(p, bool) for p in parts):
            return tuple(parts)
        return text
    lowered = text.lower()
    if lowered in ("true", "false"):
        return lowered == "true"
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


def parse_params(items: Sequence[str] | None, flag: str) -> dict[str, Any]:
    """``["alpha=10", "scale=true", "bounds=0.4,1"]`` -> ``{"alpha": 10, "scale": True,
    "bounds": (0.4, 1)}``."""
    out: dict[str, Any] = {}
    for item in items or ():
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise UsageError(f"{flag}: expected key=value, got {item!r}")
        out[key.strip()] = _scalar(value.strip())
    return out
