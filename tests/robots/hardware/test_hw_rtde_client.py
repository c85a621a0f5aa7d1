"""RtdeClient: a ur_rtde interface in a child process, whose crash is an error, not ours."""

from __future__ import annotations

import os
import signal

import pytest

from bt_cable.robots.hardware.rtde_client import RtdeClient, RtdeClientEndedError

ECHO = "rtde_child_fakes:Echo"


def test_calls_run_in_the_child_and_their_errors_come_back() -> None:
    client = RtdeClient(ECHO, ("127.0.0.1",), what="echo")
    try:
        host, pid = client.where()
        assert host == "127.0.0.1" and pid != os.getpid()
        assert client.add(2.0, 3.5) == 5.5
        assert client.call_many([("add", (1, 2)), ("isConnected", ())]) == [3, True]
        with pytest.raises(RuntimeError, match=r"^RTDEControlInterface: RTDE control script "
                                               r"is not running!$"):
            client.refuse()  # ur_rtde's message, as the in-process call would raise it
        assert client.add(1.0, 1.0) == 2.0  # an error leaves the interface in service
    finally:
        client.disconnect()
    assert not client.alive and not client.isConnected()


def test_an_interface_that_cannot_connect_raises_its_error() -> None:
    with pytest.raises(RuntimeError, match=r"^Error: Could not connect to: unreachable"):
        RtdeClient(ECHO, ("unreachable",), what="echo")


def test_a_crash_in_the_child_is_an_error_and_reconnect_starts_a_fresh_one() -> None:
    client = RtdeClient(ECHO, ("127.0.0.1",), what="chopstick control interface (127.0.0.1)")
    try:
        _, first = client.where()
        with pytest.raises(RtdeClientEndedError, match=r"chopstick control interface "
                                                       r"\(127\.0\.0\.1\): the ur_rtde client "
                                                       r"process ended \(killed by SIGSEGV\)"):
            client.crash()
        assert not client.alive and not client.isConnected()
        with pytest.raises(RtdeClientEndedError, match="killed by SIGSEGV"):
            client.add(1.0, 2.0)  # every later call says so, without waiting
        assert client.reconnect()
        _, second = client.where()
        assert second != first and client.starts == 2 and client.add(1.0, 2.0) == 3.0
    finally:
        client.disconnect()


def test_a_child_that_does_not_answer_is_ended() -> None:
    client = RtdeClient(ECHO, ("127.0.0.1",), what="echo", call_timeout=0.5)
    try:
        with pytest.raises(RtdeClientEndedError, match=r"did not answer within 0\.5 s and "
                                                       r"was ended"):
            client.block()
        assert not client.alive
    finally:
        client.disconnect()


def test_ctrl_c_is_the_parents_to_handle() -> None:
    """Ctrl-C reaches the terminal's whole process group; bt-run's safe_stop still needs
    the child to command the arm."""
    client = RtdeClient(ECHO, ("127.0.0.1",), what="echo")
    try:
        _, pid = client.where()
        os.kill(pid, signal.SIGINT)  # ignored: discarded as it is sent
        os.kill(pid, signal.SIGHUP)
        assert client.where()[1] == pid and client.add(1.0, 2.0) == 3.0
    finally:
        client.disconnect()
