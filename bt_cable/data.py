"""Data between leaves: declared outputs, the values written, and the board that holds them.

A leaf declares its outputs beside its parameters (`OUTPUTS = (Output(...), ...)`); a
tree uses one as a parameter value with `{from: <writer id>.<output>}`. The loader checks
every such read before anything runs (bt_cable/language/dataflow.py); at run time the
writer commits its outputs when it succeeds and the reader takes them when it starts.

The values live on py_trees' blackboard, under one namespace per built tree
(`/bt_cable/tree<N>/<writer id>/<output>`), so two trees built in one process (a sweep
worker, the tests) never see each other's values. Each entry is a `Datum`: the value
with who wrote it and when, which is what the recording and the attribution show.

Concurrency: the board is ticked from the runner's one thread, like the tree.
"""

from __future__ import annotations

import itertools
import weakref
from dataclasses import dataclass, field
from typing import Any

import py_trees

from bt_cable.params import DataRef, Dimension, Kind, Param, declared_kind

_TREES = itertools.count(1)


@dataclass(frozen=True, init=False)
class Output:
    """A value a leaf type writes when it succeeds, declared like a parameter:
    `Output("across", choices=("left", "right"), doc=...)`, `Output("offset", unit=LENGTH,
    doc=...)`; the kind follows from `unit=` (a quantity) or `choices=`, else `kind=`.

    Attributes:
        name: The output's name (`across` in `{from: clutter.across}`).
        doc: One-line description, with the unit in brackets for quantities.
        kind: Value type (the parameter kinds: quantity, int, bool, choice, string).
        dimension: Physical dimension (QUANTITY only, the `unit=`); values are SI floats.
        choices: The values a CHOICE output takes.
    """

    name: str
    doc: str
    kind: Kind
    dimension: Dimension | None
    choices: tuple[str, ...]

    def __init__(self, name: str, *, doc: str = "", unit: Dimension | None = None,
                 kind: Kind | None = None, choices: tuple[str, ...] = ()) -> None:
        choices = tuple(choices)
        resolved = declared_kind("output", name, doc, unit, kind, choices)
        for attribute, value in (("name", name), ("doc", doc), ("kind", resolved),
                                 ("dimension", unit), ("choices", choices)):
            object.__setattr__(self, attribute, value)

    @property
    def unit(self) -> str:
        """SI unit of the value, or '' for non-quantities."""
        return self.dimension.si_unit if self.dimension is not None else ""

    def type_text(self) -> str:
        """"length [m]", "choice (left | right)", "int"."""
        if self.dimension is not None:
            return f"{self.dimension.value} [{self.unit}]"
        if self.choices:
            return f"choice ({' | '.join(self.choices)})"
        return self.kind.value


def fit_problem(output: Output, param: Param) -> str | None:
    """Why `output`'s values cannot be `param`'s, or None when every value can be.

    Quantities must share the dimension (a length never feeds an angle); choices must be
    a subset of the parameter's (every value the writer can produce is one the reader
    accepts). A range is checked on the value when the reader starts.
    """
    if param.kind is Kind.STRING and output.kind in (Kind.STRING, Kind.CHOICE):
        return None
    if output.kind is not param.kind:
        return f"is {_kind_noun(output)}, expected {_param_noun(param)}"
    if param.kind is Kind.QUANTITY and output.dimension is not param.dimension:
        assert output.dimension is not None and param.dimension is not None
        return (f"is {output.dimension.noun} [{output.unit}], expected {param.dimension.noun} "
                f"[{param.unit}]")
    if param.kind is Kind.CHOICE:
        extra = [c for c in output.choices if c not in param.choices]
        if extra:
            return (f"can be {', '.join(extra)}, which {param.name} does not accept "
                    f"(choices: {', '.join(param.choices)})")
    return None


def _kind_noun(output: Output) -> str:
    if output.dimension is not None:
        return f"{output.dimension.noun} [{output.unit}]"
    return {Kind.INT: "an integer", Kind.BOOL: "a boolean", Kind.CHOICE: "a choice",
            Kind.STRING: "a string"}.get(output.kind, output.kind.value)


def _param_noun(param: Param) -> str:
    if param.dimension is not None:
        return f"{param.dimension.noun} [{param.unit}]"
    return {Kind.INT: "an integer", Kind.BOOL: "a boolean", Kind.CHOICE: "a choice",
            Kind.STRING: "a string"}.get(param.kind, param.kind.value)


@dataclass(frozen=True)
class Datum:
    """One value on the board and where it came from.

    Attributes:
        value: The value [SI for quantities].
        writer_type: The writer's node type (`AssessClutter`).
        writer_path: The writer's tree path.
        time: Backend clock time when it was written [s].
    """

    value: Any
    writer_type: str
    writer_path: str
    time: float


@dataclass(frozen=True)
class InputRecord:
    """A parameter a leaf took from the board when it started: what the recording shows.

    Attributes:
        ref: The reference as written (`clutter.across`).
        value: The value taken [SI].
        writer_type: Who wrote it.
        writer_path: The writer's tree path.
        time: When it was written [s].
    """

    ref: str
    value: Any
    writer_type: str
    writer_path: str
    time: float

    def to_dict(self) -> dict[str, Any]:
        return {"from": self.ref, "value": self.value, "writer": self.writer_type,
                "writer_path": self.writer_path, "t": self.time}


def _unset(namespace: str, keys: set[str]) -> None:
    for key in keys:
        py_trees.blackboard.Blackboard.unset(f"{namespace}/{key}")


@dataclass
class DataBoard:
    """One tree's outputs on py_trees' blackboard (a namespace of its own).

    Attributes:
        namespace: The blackboard namespace ("/bt_cable/tree3").
    """

    namespace: str = field(default_factory=lambda: f"/bt_cable/tree{next(_TREES)}")

    def __post_init__(self) -> None:
        self._client = py_trees.blackboard.Client(name="bt_cable.data",
                                                  namespace=self.namespace)
        self._keys: set[str] = set()
        # The values go with the tree: unset them when the board is collected.
        weakref.finalize(self, _unset, self.namespace, self._keys)

    @staticmethod
    def key(writer: str, output: str) -> str:
        """The blackboard key of an output, relative to the namespace."""
        return f"{writer}/{output}"

    def write(self, writer: str, output: str, datum: Datum) -> None:
        key = self.key(writer, output)
        if key not in self._keys:
            self._client.register_key(key, access=py_trees.common.Access.WRITE)
            self._keys.add(key)
        self._client.set(key, datum)

    def read(self, ref: DataRef) -> Datum | None:
        """The latest value written for `ref`, or None when none has been."""
        key = self.key(ref.writer, ref.key)
        if key not in self._keys:
            return None
        value = self._client.get(key)
        return value if isinstance(value, Datum) else None

    def values(self) -> dict[str, Datum]:
        """Everything written so far, by "<writer>.<output>"."""
        out: dict[str, Datum] = {}
        for key in sorted(self._keys):
            writer, _, output = key.partition("/")
            datum = self._client.get(key)
            if isinstance(datum, Datum):
                out[f"{writer}.{output}"] = datum
        return out
