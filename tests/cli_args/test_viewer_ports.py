"""The viewer's port and host: refused with a message naming them, never moved and never a hang
(found by an exploratory review: a port in use silently became the next one, so the usual
address showed another cell's page; a port out of range or a host that cannot be bound left
`cellctl view` and `run --view` waiting forever after a traceback in viser's thread, or none).

The cases that hung run in a child process under a timeout, so that a regression fails the
test instead of hanging the suite."""

from __future__ import annotations

import socket
import subprocess
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest
from tests.ports import free_port_block

from cellctl.cli import build_parser
from cellctl.errors import ConfigError
from cellctl.view import serve

JUGGLER = str(Path(__file__).resolve().parents[2] / "cells" / "juggler.toml")
HUNG_S = 60.0  # [s] a child that has not answered by then hangs as before the fix
NOT_HERE = "192.0.2.1"  # TEST-NET-1 (RFC 5737): never an address of this machine


@contextmanager
def taken_port() -> Iterator[int]:
    """A loopback port some other program listens on."""
    with socket.socket() as other:
        other.bind(("127.0.0.1", 0))
        other.listen()
        yield other.getsockname()[1]


@pytest.mark.parametrize(
    "argv",
    [
        ["view", "--port", "70000"],
        ["view", "--port", "-1"],
        ["view", "--bus-port", "0"],
        ["run", JUGGLER, "--view", "--view-port", "70000"],
    ],
)
def test_a_port_out_of_range_is_refused_by_its_option(
    capsys: pytest.CaptureFixture[str], argv: list[str]
) -> None:
    with pytest.raises(SystemExit) as exit_:  # the parser alone: before, the command hung
        build_parser(argv[0]).parse_args(argv)
    assert exit_.value.code == 2
    option = argv[-2]
    assert f"argument {option}: {argv[-1]}: a " in capsys.readouterr().err


def test_a_port_in_use_is_refused_not_moved_to_the_next() -> None:
    with taken_port() as port:
        try:
            server = serve("127.0.0.1", port)
        except ConfigError as error:
            assert f"cannot serve on 127.0.0.1:{port}: the port is in use" in str(error)
        else:
            moved_to = server.get_port()
            server.stop()
            pytest.fail(f"the viewer served on {moved_to} instead of refusing {port}")


def test_port_0_still_means_any_free_port() -> None:
    server = serve("127.0.0.1", 0)
    try:
        assert server.get_port() != 0
    finally:
        server.stop()


def _child(code: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-c", code], check=False, capture_output=True, text=True, timeout=HUNG_S
    )


@pytest.mark.parametrize(
    ("host", "port", "message"),
    [
        ("999.1.1.1", 0, "'999.1.1.1' is not an address or a known host name"),
        (NOT_HERE, 0, f"{NOT_HERE} is not an address of this machine"),
        ("127.0.0.1", 70000, "a port is 1 to 65535"),
    ],
)
def test_a_host_or_port_that_cannot_be_served_is_refused_not_a_hang(
    host: str, port: int, message: str
) -> None:
    code = f"from cellctl.view import serve; serve({host!r}, {port})"
    child = _child(code)
    assert child.returncode != 0
    assert f"cannot serve on {host}:{port}: " in child.stderr, child.stderr
    assert message in child.stderr, child.stderr


def test_cellctl_view_on_a_port_in_use_exits_with_the_message() -> None:
    """The command itself: exit 2 and the port named, where it served on port + 1."""
    bus = free_port_block(4)
    with taken_port() as port:
        code = (
            "import sys; from cellctl.cli import main; "
            f"sys.exit(main(['view', {JUGGLER!r}, '--port', '{port}', "
            f"'--bus-port', '{bus}']))"
        )
        child = _child(code)
    assert child.returncode == 2, child.stderr
    assert f"cannot serve on 127.0.0.1:{port}: the port is in use" in child.stderr
