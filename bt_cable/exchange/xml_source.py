"""A small XML reader that keeps each element's line and column, for located errors."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from xml.parsers import expat

from bt_cable.errors import Diagnostic, Location
from bt_cable.limits import MAX_FILE_BYTES, MAX_TREE_DEPTH, MAX_YAML_NODES


@dataclass
class XmlElement:
    """One element: tag, attributes in document order, children, where its tag starts."""

    tag: str
    attrs: dict[str, str]
    location: Location
    children: list[XmlElement] = field(default_factory=list)


class _RefusedError(Exception):
    def __init__(self, location: Location, message: str) -> None:
        super().__init__(message)
        self.location, self.message = location, message


def read_xml(path: Path, display: str) -> tuple[XmlElement | None, list[Diagnostic]]:
    """Parse an XML file; the root element, or None and the located problem.

    Read under the budgets of tree files (bt_cable/limits.py): at most MAX_FILE_BYTES,
    MAX_YAML_NODES elements and MAX_TREE_DEPTH + 2 levels (root, BehaviorTree, nodes);
    no DTDs, so no entity expansion.
    """
    start_at = Location(display, 1, 1)
    try:
        size = path.stat().st_size
        if size > MAX_FILE_BYTES:
            return None, [Diagnostic(start_at, f"{display} is {size} bytes, more than a tree "
                                               f"file may be ({MAX_FILE_BYTES})")]
        data = path.read_bytes()
    except OSError as exc:
        return None, [Diagnostic(start_at, f"cannot read {display}: {exc.strerror or exc}")]
    parser = expat.ParserCreate()
    parser.ordered_attributes = False
    stack: list[XmlElement] = []
    top: list[XmlElement] = []
    count = [0]

    def start(tag: str, attrs: dict[str, str]) -> None:
        here = Location(display, parser.CurrentLineNumber, parser.CurrentColumnNumber + 1)
        count[0] += 1
        if len(stack) >= MAX_TREE_DEPTH + 2:
            raise _RefusedError(here, f"nested more than {MAX_TREE_DEPTH} nodes deep")
        if count[0] > MAX_YAML_NODES:
            raise _RefusedError(here, f"more than {MAX_YAML_NODES} elements")
        element = XmlElement(tag, dict(attrs), here)
        (stack[-1].children if stack else top).append(element)
        stack.append(element)

    def end(tag: str) -> None:
        stack.pop()

    def no_dtd(*_: object) -> None:
        raise _RefusedError(Location(display, parser.CurrentLineNumber,
                                parser.CurrentColumnNumber + 1),
                       "a DOCTYPE is not allowed in a tree file")

    parser.StartElementHandler = start
    parser.EndElementHandler = end
    parser.StartDoctypeDeclHandler = no_dtd
    try:
        parser.Parse(data, True)
    except _RefusedError as exc:
        return None, [Diagnostic(exc.location, exc.message)]
    except expat.ExpatError as exc:
        where = Location(display, exc.lineno, exc.offset + 1)
        return None, [Diagnostic(where, f"XML syntax error: {expat.errors.messages[exc.code]}")]
    return (top[0] if top else None), []
