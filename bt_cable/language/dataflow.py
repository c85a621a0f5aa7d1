"""`{from: id.key}` parameter values, and the static check that a writer runs before each read.

The check is a forward data-flow analysis over the validated tree. For every node it
computes, from the set of outputs certainly written when the node starts, the sets
certainly written when it ends in SUCCESS and when it ends in FAILURE (None: that
outcome cannot happen). A leaf adds its outputs on success only. A sequence passes each
child's success set to the next child; a fallback passes each child's failure set to
the next; a parallel starts every child with the set it started with (a sibling's
write may come after a read); a retry or repeat is as good as its first attempt (later
attempts start with more); a timeout may stop its child (its failure adds nothing);
invert swaps; force_success/force_failure meet both outcomes; a guard's child starts
after its condition succeeded. A read whose value is not in the set its leaf starts
with may come before any write on some path: it is an error.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

from bt_cable.data import Output, fit_problem
from bt_cable.errors import Diagnostic, Location
from bt_cable.language.references import closest, did_you_mean
from bt_cable.language.spec import NodeSpec
from bt_cable.params import DataRef, Param
from bt_cable.registry import Category, Registry
from bt_cable.yaml_source import YMapping, YNode, YScalar, describe

FROM = "from"

Keys = frozenset[str] | None  # None: the outcome cannot happen


def read_data_ref(node: YNode, prefix: str) -> DataRef | Diagnostic | None:
    """The DataRef written as `{from: id.key}`, a Diagnostic if malformed, or None when
    `node` is not a `from:` mapping."""
    if not isinstance(node, YMapping) or node.get(FROM) is None:
        return None
    extra = [key for key, _ in node.items if key.value != FROM]
    if extra:
        return Diagnostic(extra[0].loc, f"{prefix}: a data reference is {{from: <id>.<output>}} "
                          f"alone; unexpected key '{extra[0].value}'")
    value = node.get(FROM)
    text = value.value if isinstance(value, YScalar) else None
    writer, dot, key = text.rpartition(".") if isinstance(text, str) else ("", "", "")
    assert value is not None
    if not dot or not writer or not key:
        return Diagnostic(value.loc, f"{prefix}: 'from' must name a leaf's output as "
                          f"<id>.<output> (such as clutter.across), got {describe(value)}")
    return DataRef(writer.strip(), key.strip(), value.loc)


@dataclass(frozen=True)
class _Read:
    node: NodeSpec
    param: str
    ref: DataRef


def _reads(node: NodeSpec) -> Iterator[_Read]:
    for name, value in node.params.items():
        if isinstance(value, DataRef):
            yield _Read(node, name, value)


def check_dataflow(root: NodeSpec, registry: Registry) -> list[Diagnostic]:
    """Every problem with the tree's data references: unknown writer or output, a type or
    unit that does not fit the parameter, and reads that may come before any write."""
    checker = _Flow(root, registry)
    checker.check_types()
    if not checker.diagnostics:
        checker.flow(root, frozenset())
    return checker.diagnostics


class _Flow:
    def __init__(self, root: NodeSpec, registry: Registry) -> None:
        self.root = root
        self.registry = registry
        self.diagnostics: list[Diagnostic] = []
        self.order: dict[int, int] = {id(n): i for i, n in enumerate(root.walk())}
        self.writers: dict[str, list[NodeSpec]] = {}
        self.ids: set[str] = set()
        for node in root.walk():
            if node.node_id is None:
                continue
            self.ids.add(node.node_id)
            if node.category is Category.LEAF:
                self.writers.setdefault(node.node_id, []).append(node)

    def error(self, loc: Location | None, read: _Read, message: str) -> None:
        where = loc if loc is not None else read.node.location
        self.diagnostics.append(Diagnostic(
            where, f"parameter '{read.param}' of {read.node.node_type} reads "
                   f"{read.ref.text}: {message}"))

    # -- names and types ----------------------------------------------------------------
    def check_types(self) -> None:
        for node in self.root.walk():
            if node.category is not Category.LEAF:
                continue
            declared = {p.name: p for p in self.registry.get(node.node_type).params}
            for read in _reads(node):
                self._check_read(read, declared[read.param])

    def _check_read(self, read: _Read, param: Param) -> None:
        ref = read.ref
        loc = ref.location
        writers = self.writers.get(ref.writer, [])
        if not writers:
            if ref.writer in self.ids:
                self.error(loc, read, f"'{ref.writer}' is not a leaf (only leaves write "
                           "outputs)")
                return
            hint = did_you_mean(ref.writer, self.writers)
            self.error(loc, read, f"no leaf with id '{ref.writer}' in the tree{hint}")
            return
        having = [w for w in writers if any(o.name == ref.key for o in self._outputs(w))]
        if not having:
            first = writers[0]
            names = [o.name for o in self._outputs(first)]
            if not names:
                self.error(loc, read, f"{first.node_type} '{ref.writer}' has no outputs")
                return
            match = closest(ref.key, names)
            hint = (f"; did you mean '{ref.writer}.{match}'?" if match
                    else f" (outputs: {', '.join(names)})")
            self.error(loc, read, f"{first.node_type} '{ref.writer}' has no output "
                       f"'{ref.key}'{hint}")
            return
        for writer in having:
            output = next(o for o in self._outputs(writer) if o.name == ref.key)
            problem = fit_problem(output, param)
            if problem is not None:
                self.error(loc, read, f"{writer.node_type}'s output '{ref.key}' {problem}")
                return

    def _outputs(self, node: NodeSpec) -> tuple[Output, ...]:
        return self.registry.get(node.node_type).outputs

    # -- the flow -----------------------------------------------------------------------
    def flow(self, node: NodeSpec, start: Keys) -> tuple[Keys, Keys]:
        """(written on success, written on failure) of `node` entered with `start`."""
        if node.category is Category.LEAF:
            return self._leaf(node, start)
        node_type = self.registry.get(node.node_type)
        kind = node_type.canonical
        children = node.children
        if kind == "sequence":
            current, failures = start, []
            for child in children:
                success, failure = self.flow(child, current)
                failures.append(failure)
                current = success
            return current, _meet(*failures)
        if kind == "fallback":
            current, successes = start, []
            for child in children:
                success, failure = self.flow(child, current)
                successes.append(success)
                current = failure
            return _meet(*successes), current
        if kind == "parallel":
            results = [self.flow(child, start) for child in children]
            if node.params.get("policy", "all") == "one":
                return _meet(*(s for s, _ in results)), start
            return _join(*(s for s, _ in results)), start
        if kind in ("retry", "repeat"):
            return self.flow(children[0], start)
        if kind == "timeout":
            success, _ = self.flow(children[0], start)
            return success, start
        if kind == "invert":
            success, failure = self.flow(children[0], start)
            return failure, success
        if kind == "force_success":
            success, failure = self.flow(children[0], start)
            return _meet(success, failure), None
        if kind == "force_failure":
            success, failure = self.flow(children[0], start)
            return None, _meet(success, failure)
        if kind == "guard" and len(children) == 2:
            cond_success, cond_failure = self.flow(children[0], start)
            success, failure = self.flow(children[1], cond_success)
            return success, _meet(cond_failure, failure)
        # A control node this analysis does not know: each child may run first, and
        # nothing it writes is counted after it.
        for child in children:
            self.flow(child, start)
        return start, start

    def _leaf(self, node: NodeSpec, start: Keys) -> tuple[Keys, Keys]:
        if start is not None:
            for read in _reads(node):
                if read.ref.text not in start:
                    self.error(read.ref.location, read, self._why_unwritten(read))
        written = frozenset(f"{node.node_id}.{o.name}" for o in self._outputs(node)
                            ) if node.node_id is not None else frozenset()
        return (None if start is None else start | written), start

    def _why_unwritten(self, read: _Read) -> str:
        writers = [w for w in self.writers.get(read.ref.writer, [])
                   if any(o.name == read.ref.key for o in self._outputs(w))]
        first = writers[0]
        where = f"{first.node_type} at {first.location.line}:{first.location.column}"
        if all(self.order[id(w)] > self.order[id(read.node)] for w in writers):
            return (f"it may be read before it is written: its writer ({where}) comes after "
                    "this node in the tree")
        return (f"it may be read before it is written: on some path through the tree its "
                f"writer ({where}) has not succeeded before this node starts (a fallback "
                "branch, a parallel sibling, a failure handled above, or an unknown node)")


def _meet(*sets: Keys) -> Keys:
    """Written on every one of these paths (None entries are paths that cannot happen)."""
    real = [s for s in sets if s is not None]
    if not real:
        return None
    out = real[0]
    for s in real[1:]:
        out = out & s
    return out


def _join(*sets: Keys) -> Keys:
    """Written when all of these have happened (None if one of them cannot)."""
    out: frozenset[str] = frozenset()
    for s in sets:
        if s is None:
            return None
        out = out | s
    return out
