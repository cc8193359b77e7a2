"""A device builds itself at a low priority and runs its loop at its own, real-time where it
asks to be favoured and may (in a child process: without the privilege a process's nice value
only goes up)."""

from __future__ import annotations

import json
import subprocess
import sys

from cellctl.devices.runner import PRIORITY, SETUP

CHILD = """
import json, os, sys
from cellctl.devices.runner import setup_priority, loop_priority
loop = int(sys.argv[1])
start = os.getpriority(os.PRIO_PROCESS, 0)
try:
    os.setpriority(os.PRIO_PROCESS, 0, start - 1)
    os.setpriority(os.PRIO_PROCESS, 0, start)
    privileged = True
except OSError:
    privileged = False
setup_priority(loop)
during = os.getpriority(os.PRIO_PROCESS, 0)
loop_priority("test", loop)
print(json.dumps({"privileged": privileged, "start": start, "during": during,
                  "loop": os.getpriority(os.PRIO_PROCESS, 0),
                  "fifo": os.sched_getscheduler(0) == os.SCHED_FIFO}))
"""


def _priorities(loop_nice: int) -> dict[str, int | bool]:
    """What the child saw: its privilege, its nice value at the start, during set-up and in
    the loop, and whether the loop is SCHED_FIFO."""
    out = subprocess.run(
        [sys.executable, "-c", CHILD, str(loop_nice)],
        check=True,
        capture_output=True,
        text=True,
        timeout=30,
    ).stdout
    result: dict[str, int | bool] = json.loads(out)
    return result


def test_set_up_yields_the_cpu_and_the_loop_gets_its_priority_back() -> None:
    seen = _priorities(PRIORITY)
    if seen["privileged"]:
        assert seen["during"] == SETUP
        assert seen["loop"] == PRIORITY
        assert seen["fifo"]  # a loop asking to be favoured runs real-time where it may
    else:  # it could not come back: it builds at the priority it has
        assert seen["during"] == seen["start"]


def test_a_loop_niced_past_the_set_up_value_is_left_alone() -> None:
    seen = _priorities(SETUP + 2)
    assert seen["during"] == seen["start"]
    assert seen["loop"] == SETUP + 2
    assert not seen["fifo"]  # a loop that yields (a simulated rig) is not real-time
