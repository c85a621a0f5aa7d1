"""Declared node parameters: names, kinds, units, defaults and ranges, and their parsing."""

from __future__ import annotations

import math
import re
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from enum import Enum
from typing import Any

from bt_cable.errors import DeclarationError, Location, ParameterError, quote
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


# The dimensions under short names, for declarations: `Param("depth", unit=LENGTH, ...)`.
LENGTH = Dimension.LENGTH
ANGLE = Dimension.ANGLE
FORCE = Dimension.FORCE
TORQUE = Dimension.TORQUE
SPEED = Dimension.SPEED
ANGULAR_SPEED = Dimension.ANGULAR_SPEED
TIME = Dimension.TIME
FREQUENCY = Dimension.FREQUENCY
FRACTION = Dimension.FRACTION
ADMITTANCE = Dimension.ADMITTANCE


class _Required:
    """The `default` of a parameter that must be given."""

    def __repr__(self) -> str:
        return "REQUIRED"

    def __reduce__(self) -> str:
        return "REQUIRED"  # unpickled as the module's one instance


REQUIRED: Any = _Required()
_NAME = re.compile(r"^[a-z_][a-z0-9_]*$")


def declared_kind(what: str, name: str, doc: str, unit: Dimension | None, kind: Kind | None,
                  choices: tuple[str, ...]) -> Kind:
    """Check the parts a parameter's and an output's declarations share (`what` names it:
    "parameter", "output"), and return the kind it means: `unit=` a quantity, `choices=`
    a choice, else `kind=`. DeclarationError says what is wrong."""
    if not isinstance(name, str) or not _NAME.match(name):
        raise DeclarationError(f"{what} name {name!r} must be a lower-case identifier")
    if not isinstance(doc, str) or not doc.strip():
        raise DeclarationError(f"{what} '{name}': doc= must be a one-line description")
    if unit is not None:
        if not isinstance(unit, Dimension):
            raise DeclarationError(f"{what} '{name}': unit= must be a Dimension such as "
                                   f"LENGTH, got {unit!r}")
        if kind not in (None, Kind.QUANTITY):
            raise DeclarationError(f"{what} '{name}': unit= is for quantities, not "
                                   f"kind={kind}")
        return Kind.QUANTITY
    if choices:
        if kind not in (None, Kind.CHOICE):
            raise DeclarationError(f"{what} '{name}': choices= is for choices, not "
                                   f"kind={kind}")
        return Kind.CHOICE
    if kind is None or kind is Kind.QUANTITY or kind is Kind.CHOICE:
        need = {None: "unit= (a quantity), choices= or kind=",
                Kind.QUANTITY: "unit= (its Dimension)",
                Kind.CHOICE: "choices="}[kind]
        raise DeclarationError(f"{what} '{name}': the declaration needs {need}")
    if not isinstance(kind, Kind):
        raise DeclarationError(f"{what} '{name}': kind= must be a Kind, got {kind!r}")
    return kind


class Param:
    """A parameter declared by a node type, every part named.

    `Param("length", unit=LENGTH, default=0.04, min=0.002, max=0.2, doc="stroke length")`:
    a quantity (values in its SI unit, here metres; YAML may write "4 cm"), optional with
    its default, range inclusive. Omit `default` for a required parameter. The kind follows
    from the declaration: `unit=` a quantity, `choices=` a choice, else `kind=` (INT, BOOL,
    STRING). A declaration that is incomplete or contradicts itself (a default outside its
    bounds, min above max) raises DeclarationError where it is written, at import.

    Attributes:
        name: Parameter name as written in YAML.
        doc: One-line description.
        kind: Value type.
        dimension: Physical dimension (QUANTITY only): the `unit=` of the declaration.
        default: Default value in SI (REQUIRED: none, the parameter must be given).
        minimum: Inclusive lower bound in SI, if any (`min=`).
        maximum: Inclusive upper bound in SI, if any (`max=`).
        choices: Allowed values (CHOICE only).
    """

    __slots__ = ("choices", "default", "dimension", "doc", "kind", "maximum", "minimum",
                 "name")

    name: str
    doc: str
    kind: Kind
    dimension: Dimension | None
    default: Any
    minimum: float | None
    maximum: float | None
    choices: tuple[str, ...]

    def __init__(
        self,
        name: str,
        *,
        doc: str = "",  # required: checked below, so that the message names the parameter
        unit: Dimension | None = None,
        kind: Kind | None = None,
        default: Any = REQUIRED,
        min: float | None = None,
        max: float | None = None,
        choices: tuple[str, ...] = (),
    ) -> None:
        choices = tuple(choices)
        resolved = declared_kind("parameter", name, doc, unit, kind, choices)
        for word, bound in (("min", min), ("max", max)):
            if bound is None:
                continue
            if resolved not in (Kind.QUANTITY, Kind.INT):
                raise DeclarationError(f"parameter '{name}': {word}= is for quantities and "
                                       f"integers, not a {resolved.value}")
            if isinstance(bound, bool) or not isinstance(bound, int | float) or (
                    not math.isfinite(bound)):
                raise DeclarationError(f"parameter '{name}': {word}= must be a finite "
                                       f"number, got {bound!r}")
        if min is not None and max is not None and min > max:
            raise DeclarationError(f"parameter '{name}': min={min!r} is above max={max!r}")
        for attribute, value in (("name", name), ("doc", doc), ("kind", resolved),
                                 ("dimension", unit), ("default", default),
                                 ("minimum", min), ("maximum", max), ("choices", choices)):
            object.__setattr__(self, attribute, value)
        if default is not REQUIRED:
            try:
                parsed = self.parse(default)
            except ParameterError as error:
                raise DeclarationError(f"parameter '{name}': default={default!r} does not fit "
                                       f"its own declaration: {error}") from None
            if parsed != default:
                raise DeclarationError(f"parameter '{name}': default={default!r} must be the "
                                       f"value in SI ({parsed!r})")

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError(f"Param is read-only (setting {name!r})")

    def __getstate__(self) -> dict[str, Any]:
        return {attribute: getattr(self, attribute) for attribute in self.__slots__}

    def __setstate__(self, state: dict[str, Any]) -> None:  # pickle (bt-eval's workers)
        for attribute, value in state.items():
            object.__setattr__(self, attribute, value)

    def _fields(self) -> tuple[Any, ...]:
        return tuple(getattr(self, attribute) for attribute in self.__slots__)

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Param) and self._fields() == other._fields()

    def __hash__(self) -> int:
        return hash(self._fields())

    def __repr__(self) -> str:
        parts = [repr(self.name)]
        if self.dimension is not None:
            parts.append(f"unit={self.dimension.name}")
        elif self.choices:
            parts.append(f"choices={self.choices!r}")
        else:
            parts.append(f"kind={self.kind.name}")
        if not self.required:
            parts.append(f"default={self.default!r}")
        parts += [f"{word}={bound!r}" for word, bound in
                  (("min", self.minimum), ("max", self.maximum)) if bound is not None]
        return f"Param({', '.join(parts)}, doc={self.doc!r})"

    @property
    def required(self) -> bool:
        return self.default is REQUIRED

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


class ParamValues(Mapping[str, Any]):
    """A node's parameters, parsed against its declaration: typed values [SI], read-only.

    What the loader hands a node (and what `DeclaredNode.parse_params` returns): every
    declared parameter has its value (given, else the default); a `{from: id.key}` value
    stays a DataRef, parsed when the leaf starts (bt_cable/data.py). A node given a ParamValues
    parsed against its own declaration takes it as it is: each value is parsed once.

    Attributes:
        declared: The declaration the values were parsed against.
    """

    __slots__ = ("_values", "declared")

    def __init__(self, declared: tuple[Param, ...], values: Mapping[str, Any]) -> None:
        names = [p.name for p in declared]
        if sorted(values) != sorted(names):
            raise ValueError(f"values for {sorted(values)}, declared {sorted(names)}")
        self.declared = declared
        self._values = {name: values[name] for name in names}

    def __getitem__(self, name: str) -> Any:
        return self._values[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._values)

    def __len__(self) -> int:
        return len(self._values)

    def __repr__(self) -> str:
        return f"ParamValues({self._values!r})"

    def data_refs(self) -> dict[str, DataRef]:
        """The values bound to another leaf's output, by parameter name."""
        return {k: v for k, v in self._values.items() if isinstance(v, DataRef)}
