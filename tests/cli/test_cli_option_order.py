"""Options that read a word after them: `--groot2 [PORT]`, `--view [PORT]`, `--log-level`."""

from __future__ import annotations

import logging
from pathlib import Path

import pytest
from ports import free_port_pair
from tree_texts import PRONGS_TREE

from bt_cable import backends
from bt_cable.cli import bt_eval, bt_run
from bt_cable.exchange.groot2 import Groot2Publisher
from bt_cable.language import load_tree


def _parse(argv: list[str]) -> object:
    return bt_run.build_parser().parse_intermixed_args(bt_run.optional_ports(argv))


@pytest.mark.parametrize("option,port", [("--groot2", bt_run.GROOT2_PORT),
                                         ("--view", bt_run.VIEW_PORT)])
def test_a_tree_after_an_optional_port_is_a_tree(option: str, port: int) -> None:
    dest = option.lstrip("-")
    args = _parse([option, "a.yaml", "b.yaml"])
    assert (getattr(args, dest), args.trees) == (port, ["a.yaml", "b.yaml"])
    args = _parse(["a.yaml", option, "b.yaml"])
    assert (getattr(args, dest), args.trees) == (port, ["a.yaml", "b.yaml"])
    args = _parse(["a.yaml", option, "1700"])
    assert (getattr(args, dest), args.trees) == (1700, ["a.yaml"])
    args = _parse(["a.yaml", option])
    assert (getattr(args, dest), args.trees) == (port, ["a.yaml"])
    args = _parse([option, "--debug", "a.yaml"])
    assert (getattr(args, dest), args.trees, args.debug) == (port, ["a.yaml"], True)


def test_a_bad_port_is_still_a_usage_error(capsys: pytest.CaptureFixture[str]) -> None:
    assert bt_run.main(["a.yaml", "--groot2", "70000"]) == 2
    assert "a port must be in 1..65534, got 70000" in capsys.readouterr().err
    assert bt_run.main(["a.yaml", "--groot2-host", "127.0.0.1"]) == 2
    assert "--groot2-host goes with --groot2" in capsys.readouterr().err


def test_the_publisher_binds_the_address_asked(tmp_path: Path) -> None:
    tree = tmp_path / "prongs.yaml"
    tree.write_text(PRONGS_TREE)
    spec = load_tree(tree)
    for host, bound in (("127.0.0.1", "tcp://127.0.0.1:"), ("*", "tcp://0.0.0.0:")):
        port = free_port_pair()
        publisher = Groot2Publisher(spec, port, host=host)
        publisher.start()
        try:
            assert publisher.endpoints == (f"{bound}{port}", f"{bound}{port + 1}")
        finally:
            publisher.close()


def test_bt_run_serves_groot2_on_loopback_unless_told(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setitem(backends.BACKENDS, "sim", "run_doubles:create_backend")
    hosts: dict[int, str] = {}  # start runs again as the run's recorder starts

    class Recording(Groot2Publisher):
        def start(self, tracker: object = None) -> None:
            super().start()
            hosts[id(self)] = self.endpoints[0]

    monkeypatch.setattr(bt_run, "Groot2Publisher", Recording)
    tree = tmp_path / "prongs.yaml"
    tree.write_text(PRONGS_TREE)
    port = free_port_pair()
    assert bt_run.main(["--groot2", str(port), str(tree), "--out", str(tmp_path / "a")]) == 0
    quiet = capsys.readouterr()
    assert f"Groot2 publisher on 127.0.0.1 port {port}" in quiet.out
    assert "note:" not in quiet.err
    assert bt_run.main([str(tree), "--groot2", str(port), "--groot2-host", "*",
                        "--out", str(tmp_path / "b")]) == 0
    told = capsys.readouterr()
    assert "note: the Groot2 publisher binds *: every machine" in told.err
    assert list(hosts.values()) == [f"tcp://127.0.0.1:{port}", f"tcp://0.0.0.0:{port}"]


@pytest.mark.parametrize("argv", [["--log-level", "debug", "status"],
                                  ["status", "--log-level", "debug"]])
def test_bt_eval_takes_the_log_level_before_or_after_the_subcommand(
        argv: list[str], tmp_path: Path) -> None:
    args = bt_eval.build_parser().parse_args([*argv, str(tmp_path)])
    assert args.log_level == "debug"
    bt_eval.main([*argv, str(tmp_path)])
    assert logging.getLogger("bt_cable").level == logging.DEBUG


def test_bt_eval_level_defaults_and_is_checked_after_the_subcommand(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert bt_eval.build_parser().parse_args(["status", str(tmp_path)]).log_level == "warning"
    args = bt_eval.build_parser().parse_args(["--log-level", "info", "status", str(tmp_path)])
    assert args.log_level == "info"  # not reset by the subcommand's own option
    assert bt_eval.main(["status", str(tmp_path), "--log-level", "loud"]) == 2
    assert "invalid choice: 'loud'" in capsys.readouterr().err
