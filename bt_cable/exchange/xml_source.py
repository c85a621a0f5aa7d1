"""A small XML reader that keeps each element's line and column, for located errors."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from xml.parsers import expat

from bt_cable.errors import Diagnostic, Location


@dataclass
class XmlElement:
    """One element: tag, attributes in document order, children, where its tag starts."""

    tag: str
    attrs: dict[str, str]
    location: Location
    children: list[XmlElement] = field(default_factory=list)


def read_xml(path: Path, display: str) -> tuple[XmlElement | None, list[Diagnostic]]:
    """Parse an XML file; the root element, or None and the located syntax error."""
    try:
        data = path.read_bytes()
    except OSError as exc:
        return None, [Diagnostic(Location(display, 1, 1),
                                 f"cannot read {display}: {exc.strerror or exc}")]
    parser = expat.ParserCreate()
    parser.ordered_attributes = False
    stack: list[XmlElement] = []
    top: list[XmlElement] = []

    def start(tag: str, attrs: dict[str, str]) -> None:
        here = Location(display, parser.CurrentLineNumber, parser.CurrentColumnNumber + 1)
        element = XmlElement(tag, dict(attrs), here)
        (stack[-1].children if stack else top).append(element)
        stack.append(element)

    def end(tag: str) -> None:
        stack.pop()

    parser.StartElementHandler = start
    parser.EndElementHandler = end
    try:
        parser.Parse(data, True)
    except expat.ExpatError as exc:
        where = Location(display, exc.lineno, exc.offset + 1)
        return None, [Diagnostic(where, f"XML syntax error: {expat.errors.messages[exc.code]}")]
    return (top[0] if top else None), []
