"""`cellctl run --view` holds the cell's start for the first page (`FirstPage.hold`): until it
has had `settle_s` to draw itself, or `wait_s` without a page; Ctrl-C ends the wait at once."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

import pytest

from cellctl.view import FirstPage

WAIT_S, SETTLE_S = 0.4, 0.3  # [s]
SLACK_S = 0.25  # [s] a shared machine's scheduling


class FakeServer:
    """viser's `on_client_connect`: the callback runs for a page already connected, and for
    each that connects later (`connect`)."""

    def __init__(self, connected: int = 0) -> None:
        self.callbacks: list[Callable[[object], None]] = []
        self.connected = connected

    def on_client_connect(self, callback: Callable[[object], None]) -> None:
        self.callbacks.append(callback)
        for _ in range(self.connected):
            callback(object())

    def connect(self) -> None:
        for callback in self.callbacks:
            callback(object())


def _held(page: FirstPage, stop: threading.Event | None = None) -> tuple[float, float | None]:
    since = time.monotonic()
    connected = page.hold(since, WAIT_S, SETTLE_S, stop or threading.Event())
    return time.monotonic() - since, None if connected is None else connected - since


def test_without_a_page_the_cell_waits_wait_s_then_starts() -> None:
    held, connected = _held(FirstPage(FakeServer()))  # type: ignore[arg-type]
    assert connected is None
    assert WAIT_S <= held < WAIT_S + SLACK_S


def test_a_page_that_connects_gets_settle_s_after_it() -> None:
    server = FakeServer()
    page = FirstPage(server)  # type: ignore[arg-type]
    threading.Timer(0.1, server.connect).start()
    held, connected = _held(page)
    assert connected == pytest.approx(0.1, abs=SLACK_S)
    assert connected is not None
    assert connected + SETTLE_S <= held + 1e-3 < connected + SETTLE_S + SLACK_S
    server.connect()  # a second page changes nothing
    assert page.at is not None and page.at - time.monotonic() < -SETTLE_S


def test_a_page_connected_before_the_hold_counts_from_its_connection() -> None:
    page = FirstPage(FakeServer(connected=1))  # type: ignore[arg-type]
    time.sleep(0.2)
    held, connected = _held(page)
    assert connected is not None and connected < 0.0
    assert held < SETTLE_S - 0.2 + SLACK_S


@pytest.mark.parametrize("connects", [False, True])
def test_ctrl_c_ends_the_wait_at_once(connects: bool) -> None:
    server = FakeServer(connected=int(connects))
    stop = threading.Event()
    stop.set()
    held, _ = _held(FirstPage(server), stop)  # type: ignore[arg-type]
    assert held < 0.1
