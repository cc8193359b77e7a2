"""Studies on simulated rigs that reproduce and extend the seed papers' results.

The friction-compensation study (seed 002's dither paper): `run_study(load_rig("dc-motor"))`,
or `cellctl study friction-compensation --rig dc-motor --report R.json --plot F.png`.
"""

from cellctl.study.bench import StepResponses, step_responses
from cellctl.study.friction_study import (
    CONTROLLERS,
    PAPER_TABLE,
    StudyOptions,
    StudyResult,
    four_way,
    run_study,
)
from cellctl.study.identification import Identification, identify, ramp_runs
from cellctl.study.rigs import RIGS, Rig, crs_waist_rig, dc_motor_rig, load_rig
from cellctl.study.tuner import DitherGrid, DitherTuning, held_out, tune_dither

__all__ = [
    "CONTROLLERS",
    "PAPER_TABLE",
    "RIGS",
    "DitherGrid",
    "DitherTuning",
    "Identification",
    "Rig",
    "StepResponses",
    "StudyOptions",
    "StudyResult",
    "crs_waist_rig",
    "dc_motor_rig",
    "four_way",
    "held_out",
    "identify",
    "load_rig",
    "ramp_runs",
    "run_study",
    "step_responses",
    "tune_dither",
]
