"""A device builds itself at a low priority and runs its loop at its own (in a child process:
the nice value of a process only goes one way without the privilege)."""

from __future__ import annotations

import json
import subprocess
import sys

from cellctl.devices.runner import PRIORITY, SETUP

CHILD = """
import json, os, sys
from cellctl.devices.runner import setup_priority, _set_priority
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
_set_priority("test", loop)
print(json.dumps({"privileged": privileged, "start": start, "during": during,
                  "loop": os.getpriority(os.PRIO_PROCESS, 0)}))
"""


def _priorities(loop_nice: int) -> dict[str, int | bool]:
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
    else:  # it could not come back: it builds at the priority it has
        assert seen["during"] == seen["start"]


def test_a_loop_niced_past_the_set_up_value_is_left_alone() -> None:
    seen = _priorities(SETUP + 2)
    assert seen["during"] == seen["start"]
    assert seen["loop"] == SETUP + 2
