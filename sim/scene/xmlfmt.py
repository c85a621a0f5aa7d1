"""Deterministic numbers for the scene: MJCF text (same inputs, same bytes) and the same
values set on MjSpec fields.

The scene's numbers are rounded to 7 significant digits wherever they enter the model,
whether written into MJCF text (`num`, `vec`) or set on an `mujoco.MjSpec` element
(`rounded`, `rounded_vec`): the value is the one the text carries, so a part moved from
MJCF text to MjSpec fields compiles to the same bits.
"""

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


def rounded(x: float) -> float:
    """`x` as `num` writes it (7 significant digits, tiny values 0)."""
    return float(num(x))


def rounded_vec(xs: Iterable[float] | Array) -> list[float]:
    """Each number of `xs` as `vec` writes it."""
    return [float(s) for s in vec(xs).split()]
