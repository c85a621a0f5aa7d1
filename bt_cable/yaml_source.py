"""YAML text to a small located node tree (every value knows its 1-based file:line:col)."""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any

import yaml

from bt_cable.errors import Diagnostic, Location, quote
from bt_cable.limits import MAX_FILE_BYTES, MAX_YAML_DEPTH, MAX_YAML_NODES


@dataclass(frozen=True)
class YScalar:
    """A scalar with its Python value (str, int, float, bool, None, ...)."""

    value: Any
    loc: Location


@dataclass(frozen=True)
class YMapping:
    """A mapping; keys are scalars, kept in file order (duplicates already reported)."""

    items: tuple[tuple[YScalar, YNode], ...]
    loc: Location

    def get(self, key: str) -> YNode | None:
        for k, v in self.items:
            if k.value == key:
                return v
        return None

    def key(self, key: str) -> YScalar | None:
        for k, _ in self.items:
            if k.value == key:
                return k
        return None

    def keys(self) -> list[Any]:
        return [k.value for k, _ in self.items]


@dataclass(frozen=True)
class YSequence:
    """A sequence of nodes."""

    items: tuple[YNode, ...]
    loc: Location


YNode = YScalar | YMapping | YSequence


def describe(node: YNode) -> str:
    """A short description of a node for messages: "a list", "a mapping", "5", "'x'"."""
    if isinstance(node, YMapping):
        return "a mapping"
    if isinstance(node, YSequence):
        return "a list"
    if node.value is None:
        return "nothing (null)"
    return quote(node.value)


def describe_kind(node: YNode) -> str:
    """What a node is, without its value ("a string"): for files that may not be ours."""
    if not isinstance(node, YScalar):
        return describe(node)
    if node.value is None:
        return "nothing (null)"
    kinds = {bool: "a boolean", int: "an integer", float: "a number", str: "a string"}
    return kinds.get(type(node.value), f"a {type(node.value).__name__}")


def read_source(path: str | os.PathLike[str], display: str,
                what: str = "file") -> tuple[str | None, Diagnostic | None]:
    """Read a UTF-8 input file of at most MAX_FILE_BYTES.

    Args:
        path: The file.
        display: Its name in locations.
        what: What it is, for messages ("tree file", "sweep file").

    Returns:
        (text, None), or (None, a located problem): too large, not UTF-8 (located at the
        first bad byte), or unreadable.

    Raises:
        FileNotFoundError, IsADirectoryError, NotADirectoryError: As `open` does, so that
            callers can say "not found" with their own location.
    """
    with open(path, "rb") as stream:
        data = stream.read(MAX_FILE_BYTES + 1)
    if len(data) > MAX_FILE_BYTES:
        return None, Diagnostic(Location(display, 1, 1),
                                f"{what} is larger than {MAX_FILE_BYTES // 1024} KiB (the "
                                "limit for input files); is it the right file?")
    try:
        return data.decode("utf-8"), None
    except UnicodeDecodeError as exc:
        before = data[: exc.start]
        line = before.count(b"\n") + 1
        column = len(before) - (before.rfind(b"\n") + 1) + 1
        return None, Diagnostic(Location(display, line, column),
                                f"{what} is not UTF-8 text (byte 0x{data[exc.start]:02x} at "
                                f"offset {exc.start}); save it as UTF-8")


def plain(node: YNode) -> Any:
    """The node as plain Python data (dicts, lists, scalars)."""
    if isinstance(node, YScalar):
        return node.value
    if isinstance(node, YSequence):
        return [plain(item) for item in node.items]
    return {k.value: plain(v) for k, v in node.items}


def _short_tag(tag: str) -> str:
    return "!!" + tag[len("tag:yaml.org,2002:"):] if tag.startswith("tag:yaml.org,2002:") else tag


def _loc(file: str, mark: Any) -> Location:
    return Location(file, mark.line + 1, mark.column + 1)


class _BudgetError(Exception):
    """A YAML budget was exceeded at `mark`; ends the parse with one diagnostic."""

    def __init__(self, mark: Any, message: str) -> None:
        super().__init__(message)
        self.mark = mark
        self.message = message


class _BoundedLoader(yaml.SafeLoader):
    """A safe loader that refuses nesting deeper than MAX_YAML_DEPTH while composing
    (PyYAML's composer recurses once per level; this keeps it far from Python's limit)."""

    def __init__(self, stream: str) -> None:
        super().__init__(stream)
        self._depth = 0

    def compose_node(self, parent: Any, index: Any) -> Any:
        self._depth += 1
        try:
            if self._depth > MAX_YAML_DEPTH:
                raise _BudgetError(self.peek_event().start_mark,
                                   f"nested more than {MAX_YAML_DEPTH} lists/mappings deep "
                                   "(the limit for input files)")
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1


class _Converter:
    """Turns composed yaml nodes into Y* nodes, collecting diagnostics.

    Every node converted counts against MAX_YAML_NODES, an alias once per use: a file of
    nested aliases (a "billion laughs") is refused instead of expanded.
    """

    def __init__(self, file: str) -> None:
        self.file = file
        self.diagnostics: list[Diagnostic] = []
        self._constructor = yaml.constructor.SafeConstructor()
        self._nodes = 0
        self._open: set[int] = set()  # collections being converted: an alias to one recurses

    def convert(self, node: yaml.Node) -> YNode:
        self._nodes += 1
        if self._nodes > MAX_YAML_NODES:
            raise _BudgetError(node.start_mark,
                               f"more than {MAX_YAML_NODES} values (aliases counted each "
                               "time they are used; the limit for input files)")
        loc = _loc(self.file, node.start_mark)
        if isinstance(node, yaml.ScalarNode):
            try:
                value = self._constructor.construct_object(node, deep=True)
            except yaml.YAMLError:
                self.diagnostics.append(
                    Diagnostic(loc, f"unsupported YAML tag '{_short_tag(node.tag)}' (use plain "
                               "values)")
                )
                value = node.value
            return YScalar(value, loc)
        if id(node) in self._open:
            raise _BudgetError(node.start_mark, "a YAML alias refers to a value that contains "
                               "it (a recursive alias)")
        self._open.add(id(node))
        try:
            return self._collection(node, loc)
        finally:
            self._open.discard(id(node))

    def _collection(self, node: yaml.Node, loc: Location) -> YNode:
        if isinstance(node, yaml.SequenceNode):
            return YSequence(tuple(self.convert(item) for item in node.value), loc)
        if isinstance(node, yaml.MappingNode):
            items: list[tuple[YScalar, YNode]] = []
            seen: dict[Any, Location] = {}
            for key_node, value_node in node.value:
                # Keys are names: keep their text, so `on:` or `1:` are not read as bool/int.
                key = (YScalar(key_node.value, _loc(self.file, key_node.start_mark))
                       if isinstance(key_node, yaml.ScalarNode) else self.convert(key_node))
                value = self.convert(value_node)
                if not isinstance(key, YScalar):
                    self.diagnostics.append(
                        Diagnostic(key.loc, "a mapping key must be a plain name, not "
                                   f"{describe(key)}")
                    )
                    continue
                try:
                    first = seen.get(key.value)
                except TypeError:  # unhashable scalar (cannot happen for safe scalars)
                    first = None
                if first is not None:
                    self.diagnostics.append(
                        Diagnostic(key.loc, f"duplicate key '{key.value}' (first at "
                                   f"{first.line}:{first.column})")
                    )
                    continue
                seen[key.value] = key.loc
                items.append((key, value))
            return YMapping(tuple(items), loc)
        raise TypeError(f"unexpected yaml node {type(node).__name__}")  # pragma: no cover


def error_location(error: yaml.YAMLError, file: str) -> Location:
    """Where a YAML error is: its problem mark, else its context mark, else line 1."""
    mark = getattr(error, "problem_mark", None) or getattr(error, "context_mark", None)
    return _loc(file, mark) if mark is not None else Location(file, 1, 1)


def parse_yaml(text: str, file: str) -> tuple[YNode | None, list[Diagnostic]]:
    """Parse one YAML document.

    Args:
        text: The file's contents.
        file: The file name used in locations.

    Returns:
        The located root node (None for an empty or unparsable document, or one over
        the budgets MAX_YAML_DEPTH and MAX_YAML_NODES) and the problems found (syntax
        errors, unsupported tags, duplicate keys, budgets).
    """
    try:
        fast = _compose_with_libyaml(text)
    except _BudgetError as error:
        return None, [Diagnostic(_loc(file, error.mark), error.message)]
    if fast is not _FAILED:
        return _convert(fast, file)
    loader = _BoundedLoader(text)
    try:
        composed = loader.get_single_node()
    except _BudgetError as error:
        return None, [Diagnostic(_loc(file, error.mark), error.message)]
    except yaml.MarkedYAMLError as error:
        loc = error_location(error, file)
        message = f"invalid YAML: {error.problem or error.context}"
        if error.context and error.problem and error.problem.startswith("but "):
            message = f"invalid YAML: {error.context}, {error.problem}"
        elif error.context and error.problem and error.context_mark is not None:
            where = _loc(file, error.context_mark)
            message += f" ({error.context} started at {where.line}:{where.column})"
        return None, [Diagnostic(loc, message)]
    except yaml.reader.ReaderError as error:
        before = text[: error.position]
        where = Location(file, before.count("\n") + 1, len(before) - (before.rfind("\n") + 1) + 1)
        return None, [Diagnostic(where, f"invalid YAML: character {error.character!r} is not "
                                 "allowed in YAML (a control character?)")]
    except yaml.YAMLError as error:
        return None, [Diagnostic(Location(file, 1, 1), f"invalid YAML: {error}")]
    finally:
        loader.dispose()
    return _convert(composed, file)


def _convert(composed: yaml.Node | None, file: str) -> tuple[YNode | None, list[Diagnostic]]:
    if composed is None:
        return None, []
    converter = _Converter(file)
    try:
        return converter.convert(composed), converter.diagnostics
    except _BudgetError as error:
        return None, [Diagnostic(_loc(file, error.mark), error.message)]


_CSafeLoader: Any = getattr(yaml, "CSafeLoader", None)
_FAILED = object()
_OPEN = (yaml.MappingStartEvent, yaml.SequenceStartEvent)
_CLOSE = (yaml.MappingEndEvent, yaml.SequenceEndEvent)


def _compose_with_libyaml(text: str) -> Any:
    """Compose with libyaml (about 20x faster than PyYAML's Python composer) after
    checking the nesting depth on its event stream (libyaml's composer recurses in C).

    Returns:
        The composed node (None for an empty document), or _FAILED when libyaml is not
        installed or the text has a YAML error: the Python loader then reads it, so that
        errors are located and worded the same everywhere.

    Raises:
        _BudgetError: Nesting deeper than MAX_YAML_DEPTH.
    """
    if _CSafeLoader is None:
        return _FAILED
    try:
        depth = 0
        for event in yaml.parse(text, Loader=_CSafeLoader):
            if isinstance(event, _OPEN):
                depth += 1
                if depth >= MAX_YAML_DEPTH:
                    raise _BudgetError(event.start_mark,
                                       f"nested more than {MAX_YAML_DEPTH} lists/mappings "
                                       "deep (the limit for input files)")
            elif isinstance(event, _CLOSE):
                depth -= 1
        return yaml.compose(text, Loader=_CSafeLoader)
    except yaml.YAMLError:
        return _FAILED
