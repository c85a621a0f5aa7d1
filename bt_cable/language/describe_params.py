"""Human-readable summaries of declared parameters, shared by the catalogue and the schema."""

from __future__ import annotations

from typing import Any

from bt_cable.params import Kind, Param


def format_value(value: Any, param: Param) -> str:
    """A value [SI] with its unit: "0.04 m", "true", "left", "3"."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float | int) and param.kind is Kind.QUANTITY:
        unit = param.unit
        return f"{value:g}" if unit in ("", "1") else f"{value:g} {unit}"
    return str(value)


def kind_text(param: Param) -> str:
    """The parameter's type: "length [m; m, cm, mm, um]", "int", "choice", ..."""
    if param.kind is Kind.QUANTITY and param.dimension is not None:
        units = ", ".join(param.dimension.units)
        return f"{param.dimension.value} [{param.unit}; units: {units}]"
    return param.kind.value


def details(param: Param) -> list[str]:
    """Default, range and choices as short phrases."""
    parts = ["required" if param.required else f"default {format_value(param.default, param)}"]
    if param.minimum is not None and param.maximum is not None:
        parts.append(
            f"range {format_value(param.minimum, param)} .. {format_value(param.maximum, param)}"
        )
    elif param.minimum is not None:
        parts.append(f"min {format_value(param.minimum, param)}")
    elif param.maximum is not None:
        parts.append(f"max {format_value(param.maximum, param)}")
    if param.choices:
        parts.append(f"choices {' | '.join(param.choices)}")
    return parts
