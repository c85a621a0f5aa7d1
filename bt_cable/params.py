"""Declared node parameters: names, kinds, units, defaults and ranges, and their parsing."""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from enum import Enum
from typing import Any

from bt_cable.errors import Location, ParameterError, quote
from bt_cable.limits import MAX_INT_PARAM


class Dimension(Enum):
    """Physical dimension of a quantity parameter; values become SI floats."""

    LENGTH = "length"
    ANGLE = "angle"
    FORCE = "force"
    TORQUE = "torque"
    SPEED = "speed"
    ANGULAR_SPEED = "angular_speed"
    TIME = "time"
    FREQUENCY = "frequency"
    FRACTION = "fraction"
    ADMITTANCE = "admittance"
    """Speed per force, (m/s)/N: how fast a compliant motion yields to a push."""

    @property
    def si_unit(self) -> str:
        return _SI_UNIT[self]

    @property
    def units(self) -> tuple[str, ...]:
        return tuple(_UNITS[self])

    @property
    def noun(self) -> str:
        """The dimension's name with its indefinite article ("a length", "an angle")."""
        word = self.value.replace("_", " ")
        return f"{'an' if word[0] in 'aeiou' else 'a'} {word}"


_SI_UNIT: dict[Dimension, str] = {
    Dimension.LENGTH: "m",
    Dimension.ANGLE: "rad",
    Dimension.FORCE: "N",
    Dimension.TORQUE: "N*m",
    Dimension.SPEED: "m/s",
    Dimension.ANGULAR_SPEED: "rad/s",
    Dimension.TIME: "s",
    Dimension.FREQUENCY: "Hz",
    Dimension.FRACTION: "1",
    Dimension.ADMITTANCE: "m/s/N",
}

# Unit symbol -> factor to SI, per dimension.
_UNITS: dict[Dimension, dict[str, float]] = {
    Dimension.LENGTH: {"m": 1.0, "cm": 1e-2, "mm": 1e-3, "um": 1e-6},
    Dimension.ANGLE: {"rad": 1.0, "deg": math.pi / 180.0},
    Dimension.FORCE: {"N": 1.0, "mN": 1e-3},
    Dimension.TORQUE: {"N*m": 1.0, "Nm": 1.0, "N m": 1.0},
    Dimension.SPEED: {"m/s": 1.0, "cm/s": 1e-2, "mm/s": 1e-3},
    Dimension.ANGULAR_SPEED: {"rad/s": 1.0, "deg/s": math.pi / 180.0},
    Dimension.TIME: {"s": 1.0, "ms": 1e-3, "min": 60.0},
    Dimension.FREQUENCY: {"Hz": 1.0, "kHz": 1e3},
    Dimension.FRACTION: {"%": 1e-2},
    Dimension.ADMITTANCE: {"m/s/N": 1.0, "cm/s/N": 1e-2, "mm/s/N": 1e-3},
}

_MAX_QUANTITY_CHARS = 64  # no quantity is longer; longer text is refused unscanned
_QUANTITY = re.compile(r"^\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*(.*?)\s*$")


def known_unit_dimension(unit: str) -> Dimension | None:
    """Return the dimension a unit symbol belongs to, or None if unknown."""
    for dim, table in _UNITS.items():
        if unit in table:
            return dim
    return None


def parse_quantity(value: Any, dimension: Dimension) -> float:
    """Convert `value` (a number, or a string such as "5 cm") to an SI float.

    A bare number is taken as SI. Raises ParameterError naming the accepted units.
    """
    if isinstance(value, bool):
        raise ParameterError(f"expected {dimension.noun}, got a boolean")
    if isinstance(value, int | float):
        result = float(value)
    elif isinstance(value, str):
        match = _QUANTITY.match(value) if len(value) <= _MAX_QUANTITY_CHARS else None
        if match is None:
            raise ParameterError(
                f"expected {dimension.noun} such as '5 {dimension.units[-1]}', got {quote(value)}"
            )
        number, unit = float(match.group(1)), match.group(2)
        if unit == "":
            result = number
        else:
            table = _UNITS[dimension]
            if unit not in table:
                other = known_unit_dimension(unit)
                accepted = ", ".join(table)
                if other is not None:
                    raise ParameterError(
                        f"unit '{unit}' is {other.noun}, expected {dimension.noun} "
                        f"(units: {accepted})"
                    )
                raise ParameterError(
                    f"unknown unit '{unit}' for {dimension.noun} (units: {accepted})"
                )
            result = number * table[unit]
    else:
        raise ParameterError(f"expected {dimension.noun}, got {type(value).__name__}")
    if not math.isfinite(result):
        word = dimension.value.replace("_", " ")
        raise ParameterError(f"expected a finite {word}, got {quote(value)}")
    return result


@dataclass(frozen=True)
class DataRef:
    """A parameter value taken at run time from another leaf's output (`{from: id.key}`).

    Attributes:
        writer: The `id` of the leaf that writes the value.
        key: The name of the output the writer declares.
        location: Where the reference is written, for messages; None if unknown.
    """

    writer: str
    key: str
    location: Location | None = field(default=None, compare=False)

    @property
    def text(self) -> str:
        """The reference as written: "clutter.across"."""
        return f"{self.writer}.{self.key}"

    def __str__(self) -> str:
        return f"{{from: {self.text}}}"


class Kind(Enum):
    """The type of a declared parameter."""

    QUANTITY = "quantity"
    INT = "int"
    BOOL = "bool"
    CHOICE = "choice"
    STRING = "string"


@dataclass(frozen=True)
class Param:
    """A parameter declared by a node type.

    Attributes:
        name: Parameter name as written in YAML.
        doc: One-line description.
        kind: Value type.
        dimension: Physical dimension (QUANTITY only).
        default: Default value in SI (None means required).
        minimum: Inclusive lower bound in SI, if any.
        maximum: Inclusive upper bound in SI, if any.
        choices: Allowed values (CHOICE only).
    """

    name: str
    doc: str
    kind: Kind = Kind.QUANTITY
    dimension: Dimension | None = None
    default: Any = None
    minimum: float | None = None
    maximum: float | None = None
    choices: tuple[str, ...] = field(default_factory=tuple)

    def __post_init__(self) -> None:
        if self.kind is Kind.QUANTITY and self.dimension is None:
            raise ValueError(f"parameter '{self.name}': a quantity needs a dimension")
        if self.kind is Kind.CHOICE and not self.choices:
            raise ValueError(f"parameter '{self.name}': a choice needs choices")

    @property
    def required(self) -> bool:
        return self.default is None

    @property
    def unit(self) -> str:
        """SI unit of the value, or '' for non-quantities."""
        return self.dimension.si_unit if self.dimension is not None else ""

    def parse(self, value: Any) -> Any:
        """Validate and convert one YAML value; raises ParameterError."""
        if self.kind is Kind.QUANTITY:
            assert self.dimension is not None
            result: Any = parse_quantity(value, self.dimension)
        elif self.kind is Kind.INT:
            if isinstance(value, bool) or not isinstance(value, int):
                raise ParameterError(f"expected an integer, got {quote(value)}")
            if abs(value) > MAX_INT_PARAM:  # bounded even where no maximum is declared
                raise ParameterError(f"{quote(value)} is out of range (integers are limited "
                                     f"to +-{MAX_INT_PARAM})")
            result = value
        elif self.kind is Kind.BOOL:
            if not isinstance(value, bool):
                raise ParameterError(f"expected true or false, got {quote(value)}")
            return value
        elif self.kind is Kind.CHOICE:
            if value not in self.choices:
                raise ParameterError(
                    f"expected one of {', '.join(self.choices)}; got {quote(value)}"
                )
            return value
        else:
            if not isinstance(value, str):
                raise ParameterError(f"expected a string, got {quote(value)}")
            return value
        if self.minimum is not None and result < self.minimum:
            raise ParameterError(
                f"{_fmt(result, self)} is below the minimum {_fmt(self.minimum, self)}"
            )
        if self.maximum is not None and result > self.maximum:
            raise ParameterError(
                f"{_fmt(result, self)} is above the maximum {_fmt(self.maximum, self)}"
            )
        return result


def _fmt(value: float, param: Param) -> str:
    unit = f" {param.unit}" if param.unit and param.unit != "1" else ""
    return f"{value:g}{unit}"


def resolve_params(
    declared: Sequence[Param], given: Mapping[str, Any]
) -> dict[str, Any]:
    """Parse `given` against `declared` with defaults; ParameterError on the first problem.

    The tree loader validates with locations first; this is the programmatic path. A
    DataRef value (`{from: id.key}`) is kept as it is: the leaf reads and parses it when
    it starts (bt_cable/data.py).
    """
    table = {p.name: p for p in declared}
    unknown = sorted(set(given) - set(table))
    if unknown:
        raise ParameterError(
            f"unknown parameter(s) {', '.join(unknown)}; expected {', '.join(table) or 'none'}"
        )
    result: dict[str, Any] = {}
    for param in declared:
        if param.name in given:
            value = given[param.name]
            result[param.name] = value if isinstance(value, DataRef) else param.parse(value)
        elif param.required:
            raise ParameterError(f"missing required parameter '{param.name}'")
        else:
            result[param.name] = param.default
    return result
