"""Mangled tree files give diagnostics, never a stray yaml/Key/Type error."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
from test_language_schema import GOOD

from bt_cable.language import check_tree
from bt_cable.registry import Registry

SUB = "bt_cable: 1\nparams: {depth: 4 cm}\nroot:\n  NeedsLength: {length: '${depth}'}\n"


def _mutate(text: str, rng: np.random.Generator) -> str:
    choice = rng.integers(5)
    i = int(rng.integers(len(text)))
    j = min(len(text), i + int(rng.integers(1, 12)))
    if choice == 0:
        return text[:i] + text[j:]  # delete a span
    if choice == 1:
        return text[:i] + text[i:j] * 2 + text[j:]  # duplicate a span
    if choice == 2:
        lines = text.splitlines(keepends=True)
        a, b = (int(k) for k in rng.integers(len(lines), size=2))
        lines[a], lines[b] = lines[b], lines[a]
        return "".join(lines)
    if choice == 3:
        junk = ["{", "]", ":", "- ", "\n  ", "${x}", "!!", "&a ", "*a", "~", "[]", "  "]
        return text[:i] + junk[int(rng.integers(len(junk)))] + text[i:]
    return text[:i] + text[i:j].upper() + text[j:]


def test_mutated_trees_only_produce_diagnostics(
    write: Callable[..., Path], registry: Registry
) -> None:
    write(SUB, "sub.yaml")
    assert check_tree(write(GOOD), registry=registry) == []
    rng = np.random.default_rng(7)
    reported = 0
    for _ in range(200):
        text = GOOD
        for _ in range(int(rng.integers(1, 4))):
            text = _mutate(text, rng)
        path = write(text)
        found = check_tree(path, registry=registry)  # must not raise
        reported += bool(found)
        assert all(d.location.line >= 1 and d.location.column >= 1 for d in found)
    assert reported > 100  # most mutations break the tree
