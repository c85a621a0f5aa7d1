"""Deterministic number formatting for generated MJCF (same inputs, same bytes)."""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
import numpy.typing as npt

Array = npt.NDArray[np.float64]


def num(x: float) -> str:
    """One number with 7 significant digits, without trailing noise ("-0" becomes "0")."""
    v = float(x)
    if abs(v) < 5e-10:
        return "0"
    return f"{v:.7g}"


def vec(xs: Iterable[float] | Array) -> str:
    """A space-separated vector of numbers."""
    return " ".join(num(float(x)) for x in np.asarray(list(xs) if not isinstance(xs, np.ndarray)
                                                       else xs, dtype=float).reshape(-1))
