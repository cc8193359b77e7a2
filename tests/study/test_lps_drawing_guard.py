"""The sensor-based run's guard: a bad tool sensor or a hard contact stops, lifts and holds."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from cellctl.errors import ConfigError
from cellctl.sensors.hybrid import HybridSample
from cellctl.study.lps_drawing_config import parse_lps_drawing
from cellctl.study.lps_drawing_guard import Guard, GuardInput, GuardSpec, Retreat
from cellctl.study.lps_drawing_run import CELLS_DIR, load_cell_tables, run_lps_drawing
from cellctl.study.lps_drawing_world import World

CELL = CELLS_DIR / "lps-drawing.toml"
J = np.hstack([np.eye(3), np.zeros((3, 2))])  # tip moves as the first three joints


def _sample(t: float, q: np.ndarray, p: np.ndarray, **kw: Any) -> GuardInput:
    fields: dict[str, Any] = {"e_P": np.zeros(3), "force": 1.0, "pressing": True}
    fields.update(kw)
    return GuardInput(t=t, q=q, p_S=p, J_S=J, **fields)


def test_consistent_samples_pass_and_each_limit_trips_with_its_reason() -> None:
    q, p = np.zeros(5), np.zeros(3)
    guard = Guard(GuardSpec())
    for k in range(10):  # the tip moves as the Jacobian says: no innovation
        q = q + 0.001
        p = J @ q
        assert guard.check(_sample(0.005 * k, q, p)) is None
    trip = Guard(GuardSpec()).check(_sample(0.0, q, p, force=3.5))
    assert trip is not None and "contact force 3.50 N past the 3 N limit" in trip.reason
    trip = guard.check(_sample(0.1, q, p + np.array([0.003, 0.0, 0.0])))
    assert trip is not None and "LPS innovation 3.00 mm past the 2 mm limit" in trip.reason
    assert guard.trip == trip
    assert guard.check(_sample(0.2, q, p, force=9.0)) is None  # stopped once, for good
    off = Guard(GuardSpec()).check(_sample(0.0, q, p, e_P=np.array([0.0025, 0.0, 0.01])))
    assert off is not None and "2.50 mm off the path while pressing" in off.reason
    # Off the paper the path error is the approach's, not a fault.
    assert Guard(GuardSpec()).check(_sample(0.0, q, p, e_P=np.ones(3), pressing=False)) is None


def test_the_retreat_lifts_on_the_model_and_then_holds() -> None:
    spec = GuardSpec(lift=0.01, lift_speed=0.02)
    retreat = Retreat(np.zeros(5), J, 1.0, spec)
    q, v = retreat.reference(1.25)
    np.testing.assert_allclose(J @ v, [0.0, 0.0, 0.02], atol=1e-12)
    np.testing.assert_allclose(J @ q, [0.0, 0.0, 0.005], atol=1e-12)
    q, v = retreat.reference(3.0)
    np.testing.assert_allclose(J @ q, [0.0, 0.0, 0.01], atol=1e-12)
    assert not v.any()


def _run(**tables: dict[str, Any]) -> dict[str, Any]:
    data = load_cell_tables(CELL)
    data["cell"]["duration_s"] = 1.4  # the touch-down, and time to see the stop hold
    for name, values in tables.items():
        data.setdefault(name, {}).update(values)
    return run_lps_drawing(data, base_dir=CELL.parent, source=str(CELL), traces=True)


def _assert_lifted_and_held(r: dict[str, Any]) -> None:
    s = r["traces"]["sensor"]
    after = s["t"] >= r["stopped"]["t_s"] + 0.6  # the 10 mm lift at 20 mm/s is over
    assert after.any()
    assert not s["force"][after].any()  # off the paper
    z = s["tip_P"][after, 2]
    assert z.min() > 0.005  # [m] lifted
    # Held: the tip moves only with the palette under it (no joint motion): its height stays.
    assert np.ptp(z) < 5e-4
    assert not r["targets"]["no guard stop"]


def test_a_noisy_tip_sensor_stops_the_arm() -> None:
    """5 mm of LPS noise had pressed the pen at 17 N and dragged it 37 mm off the path."""
    r = _run(lps={"noise_mm": 5.0})
    assert r["stopped"] is not None and "LPS innovation" in r["stopped"]["reason"]
    _assert_lifted_and_held(r)


def test_a_late_tip_sensor_stops_the_arm() -> None:
    """60 ms of LPS latency: consistent samples, but the pen wanders millimetres off the path."""
    r = _run(lps={"latency_s": 0.06})
    assert r["stopped"] is not None and "off the path while pressing" in r["stopped"]["reason"]
    _assert_lifted_and_held(r)


def test_a_hard_contact_stops_the_arm() -> None:
    """A pen spring 30 times stiffer than the controller's guess: the touch-down slams."""
    r = _run(contact={"stiffness": 30000.0})
    assert r["stopped"] is not None and "contact force" in r["stopped"]["reason"]
    _assert_lifted_and_held(r)


def test_the_committed_cell_is_not_stopped() -> None:
    r = _run()
    assert r["stopped"] is None and r["targets"]["no guard stop"]


@pytest.mark.parametrize(
    ("guard", "match"),
    [
        ({"max_force_n": 0.5}, r"x.toml: \[guard\] max_force_n: 0.5 N must exceed \[servo\] force"),
        ({"lift_mm": 0.0}, r"x.toml: \[guard\] lift_mm: must be > 0, got 0"),
        ({"max_force": 3.0}, r"\[guard\] max_force: unknown key; valid: lift_mm"),
    ],
)
def test_bad_limits_are_named(guard: dict[str, Any], match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        parse_lps_drawing({"guard": guard}, source="x.toml")
    with pytest.raises(ConfigError, match="max_force"):
        GuardSpec(max_force=0.0)


def test_the_cell_file_states_the_limits() -> None:
    guard = parse_lps_drawing(load_cell_tables(CELL), base_dir=CELL.parent).guard
    assert guard == GuardSpec(max_force=3.0, max_innovation=0.002, max_path_error=0.002)


def test_a_tip_sensor_jump_trips_the_guard_through_a_learning_estimator(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """The tip LPS steps 2.2 mm at 1.8 s while Broyden keeps learning: the guard must judge the
    sample on the estimate from before it. The estimate that had folded the sample in explained
    12 % of the jump (1.93 mm, under the 2 mm limit) and the arm drew on."""
    jump_at, jump = 1.8, np.array([0.0022, 0.0, 0.0])  # [s], [m] in S
    arrived = World.arrived

    def jumped(self: World) -> list[HybridSample]:
        return [s._replace(p_S=s.p_S + jump) if s.stamp >= jump_at else s for s in arrived(self)]

    monkeypatch.setattr(World, "arrived", jumped)
    r = _run(estimator={"kind": "broyden"})
    assert r["stopped"] is not None, "the jump went unseen"
    assert r["stopped"]["t_s"] == pytest.approx(jump_at)
    assert "LPS innovation 2.2" in r["stopped"]["reason"]
