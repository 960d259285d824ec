"""Formatting and option parsing shared by the claim checks: JSON-friendly floats, choice options,
belief rows, element names."""


from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from apverify.errors import UsageError


def fl(x, digits: int = 12):
    """A JSON-friendly float (rounded), or the input unchanged when it is not a number."""
    try:
        v = float(x)
    except (TypeError, ValueError):
        return x
    return round(v, digits) if math.isfinite(v) else v


def parse_choice(name: str, value, allowed: Sequence[str]):
    """Validate a string option against ``allowed`` (a number passes through for shifts)."""
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return float(value)
    if value not in allowed:
        raise UsageError(f"option {name}: expected one of {', '.join(allowed)} or a number, found {value!r}")
    return value

def belief_rows(B, digits: int = 12) -> list[list[float]]:
    """The beliefs of a check as JSON rows (``b0`` first), so that a result names every belief it used."""
    return [[fl(x, digits) for x in b] for b in np.asarray(B, float)]

def element_names(model, full: bool = False) -> list[str]:
    """Names of the lattice elements: the sensors (and, with ``full``, the movements)."""
    names = list(getattr(model, "sensor_names", None) or [str(i) for i in range(model.n_sensors)])
    if full and getattr(model, "has_movements", False):
        names += [f"move:{m}" for m in model.movement_names]
    return names

def held_word(held) -> str:
    """A three-valued bound decision (``True``/``False``/``None``) as the word the reasons print."""
    return {True: "held", False: "FAILED", None: "undecided (within the tolerance band)"}[held]
