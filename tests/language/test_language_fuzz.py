"""Fuzz: 10,000 mutated and hostile tree files through `bt-run --check`, in process.

Every case must end with exit 0 or 2, print no traceback and no internal error, finish
well inside a generous per-case bound (a hang detector, not a timing test), and the
whole run must not grow the process by more than a bounded amount (an alias bomb
expanded, or a recursion blown, would). The generator is seeded: a failure names its
case and the case's text is written beside the report.
"""

from __future__ import annotations

import contextlib
import copy
import io
import json
import random
import resource
import shutil
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from test_language_robustness import _mutate

from bt_cable.cli.bt_run import main
from bt_cable.limits import MAX_TREE_DEPTH, MAX_YAML_DEPTH

TREES = Path(__file__).resolve().parents[2] / "trees"
CASES = 10_000
SEED = 15
CASE_BOUND_S = 10.0  # typical cases take milliseconds; only a hang or a blow-up exceeds it
GROWTH_BOUND_MIB = 300
_Dumper: Any = getattr(yaml, "CSafeDumper", yaml.SafeDumper)
_Loader: Any = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
JUNK: list[Any] = [None, True, -1, 0, 2**70, -(10**30), 1e308, float("nan"), "", " ",
                   "${", "${nope}", "${x}${y}", "5 parsecs", "\u202eevil", "a/b", "l1\nl2",
                   "x" * 5000, [], {}, [1, [2, [3]]], {"a": {"b": None}}, "Cmob",
                   {"include": {"file": "/etc/passwd"}}, {"include": {"file": "p1_empty.yaml"}}]


def _structural(data: Any, rng: random.Random) -> Any:
    """Mutate parsed YAML data in place-ish: replace, drop, duplicate or wrap a value."""
    if isinstance(data, dict) and data:
        key = rng.choice(list(data))
        op = rng.randrange(5)
        if op == 0:
            data[key] = rng.choice(JUNK)
        elif op == 1:
            del data[key]
        elif op == 2:
            data[f"{key}{rng.choice(['', 'x', '_'])}"] = data[key]
        elif op == 3:
            data[key] = {rng.choice(["sequence", "retry", "invert", "Comb"]): data[key]}
        else:
            data[key] = _structural(data[key], rng)
        return data
    if isinstance(data, list) and data:
        i = rng.randrange(len(data))
        op = rng.randrange(4)
        if op == 0:
            data[i] = rng.choice(JUNK)
        elif op == 1:
            data.insert(i, data[i])
        elif op == 2:
            del data[i]
        else:
            data[i] = _structural(data[i], rng)
        return data
    return rng.choice(JUNK) if rng.random() < 0.5 else data


def _deep(rng: random.Random) -> str:
    depth = rng.choice([MAX_TREE_DEPTH - 1, MAX_TREE_DEPTH, MAX_TREE_DEPTH + 1,
                        MAX_YAML_DEPTH - 1, MAX_YAML_DEPTH + 1, 5000])
    if rng.random() < 0.5:
        return "bt_cable: 1\nroot: " + "{invert: {child: " * depth + "Close" + "}}" * depth
    return "bt_cable: 1\nroot: " + "[" * depth + "]" * depth


def _bomb(rng: random.Random) -> str:
    width = rng.choice([3, 9])
    lines = ["bt_cable: 1", "root: Close", "a0: &a0 [" + ", ".join(["lol"] * width) + "]"]
    lines += [f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * width) + "]" for i in range(1, 9)]
    return "\n".join(lines) + "\n"


def _random_yaml(rng: random.Random) -> str:
    def value(depth: int) -> Any:
        kind = rng.randrange(4 if depth < 6 else 1)
        if kind == 0:
            return rng.choice(JUNK[:-4])
        if kind == 1:
            return [value(depth + 1) for _ in range(rng.randrange(4))]
        return {rng.choice(["bt_cable", "root", "params", "name", "doc", "sequence",
                            "children", "child", "Comb", "length", "id", "vary",
                            "include", "file"]): value(depth + 1)
                for _ in range(rng.randrange(4))}
    return str(yaml.dump(value(0), Dumper=_Dumper))


def _cases(sources: list[str], rng: random.Random, nrng: np.random.Generator) -> list[
        Callable[[], str]]:
    """One generator per case kind, chosen with their weights for each case."""
    parsed = [yaml.load(text, Loader=_Loader) for text in sources]
    small = [text for text in sources if len(text) < 2000]

    def text_mutation() -> str:
        text = rng.choice(small)
        for _ in range(rng.randint(1, 3)):
            text = _mutate(text, nrng)
        return text

    def structural() -> str:
        data = copy.deepcopy(rng.choice(parsed))
        for _ in range(rng.randint(1, 4)):
            data = _structural(data, rng)
        if rng.random() < 0.8:  # JSON is YAML, and json.dumps is fast
            try:
                return json.dumps(data, ensure_ascii=False, indent=rng.choice([None, 1, 2]))
            except ValueError:  # the mutations made a value contain itself: YAML has aliases
                pass
        return str(yaml.dump(data, Dumper=_Dumper, allow_unicode=True))

    weighted = [(structural, 70), (text_mutation, 24), (lambda: _random_yaml(rng), 5),
                (lambda: _deep(rng), 1)]
    kinds = rng.choices([k for k, _ in weighted], [w for _, w in weighted], k=CASES - 3)
    return [*kinds, lambda: _bomb(rng), lambda: _bomb(rng), lambda: _deep(rng)]


def test_10000_fuzzed_trees_exit_0_or_2_without_traceback(tmp_path: Path) -> None:
    for tree in TREES.glob("*.yaml"):  # includes resolve beside the case file
        shutil.copy(tree, tmp_path / tree.name)
    sources = [p.read_text() for p in sorted(TREES.glob("*.yaml"))]
    rng, nrng = random.Random(SEED), np.random.default_rng(SEED)
    statuses = {0: 0, 2: 0}
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    slowest = 0.0
    for index, make in enumerate(_cases(sources, rng, nrng)):
        text = make()
        case_file = tmp_path / f"fuzz{index}.yaml"  # a new file: no rewrite-in-place flush
        case_file.write_text(text, encoding="utf-8", errors="surrogatepass")
        out, err = io.StringIO(), io.StringIO()
        started = time.perf_counter()
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            status = main(["--check", str(case_file)])
        took = time.perf_counter() - started
        slowest = max(slowest, took)
        report = err.getvalue()
        if (status not in statuses or "Traceback" in report or "internal error" in report
                or took > CASE_BOUND_S):
            (tmp_path / f"failed_case_{index}.yaml").write_text(text, errors="surrogatepass")
            raise AssertionError(f"case {index} (seed {SEED}): exit {status} in {took:.1f} s"
                                 f"\n{report[:2000]}")
        assert (status == 0) == (out.getvalue() == f"ok: {case_file}\n")
        assert len(report.splitlines()) <= 51  # 50 problems, then "... and N more"
        statuses[status] += 1
        case_file.unlink()
    grown_mib = (resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before) / 1024
    assert grown_mib < GROWTH_BOUND_MIB, f"grew {grown_mib:.0f} MiB (slowest {slowest:.2f} s)"
    assert statuses[0] > 300 and statuses[2] > 5000  # both outcomes are exercised
