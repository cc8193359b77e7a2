"""The documentation figures' recorder and plots, on a short campaign (a smoke test: the PNGs
are written; what they show is looked at in docs/pendulum.md)."""

from __future__ import annotations

from pathlib import Path

from cellctl.control.pendulum_campaign import CampaignSpec
from cellctl.control.pendulum_plot import plot_stabilisers, plot_swing_up, record_traces


def test_a_short_trial_is_recorded_and_drawn(tmp_path: Path) -> None:
    spec = CampaignSpec(swing_ups=(), stabilisers=("smc",), tip_mass_changes=(0.0,), hold_s=1.0)
    (trace,) = record_traces(spec)
    assert trace.kind == "stabilise" and trace.stabiliser == "smc"
    assert trace.t_catch is not None and trace.result["held"] is True
    assert trace.mode[0] == 1 and trace.mode[-1] == 2  # swinging up, then stabilising
    assert trace.t[-1] >= trace.t_catch + 1.0 and len(trace.t) == len(trace.theta)
    plot_swing_up(trace, tmp_path / "swing-up.png")
    plot_stabilisers([trace], tmp_path / "stabilisers.png")
    for name in ("swing-up", "stabilisers"):
        assert (tmp_path / f"{name}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
