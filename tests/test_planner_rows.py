"""Issue 23's regression rows: realistic.toml with one change each, a user's
first own move; each must plan and arrive (in-process, short runs)."""

from __future__ import annotations

import json

import pytest

import crane_mj
from crane_mj.plant import build_model, plant_from_scenario
from crane_mj.plant.model import travel_limits
from crane_mj.scenario import load_scenario
from crane_mj.controllers.planned import PLAN_FORCE_FRACTION, PLAN_SPEED_FRACTION
from crane_mj.sim.planner import plan_axis
from crane_mj.sim.run import controllers_for

#: The held-out crane: a 14 m rope hoisted to 8 m, 25 t, 11 m x 6 m, both drives 1.2 m/s and 0.25 m/s^2.
HELD_OUT = ["crane.rope_length=14", "hoist.target_length=8", "crane.payload_mass=25000", "reference.x=11",
            "reference.y=6", "drive_x.speed_limit=1.2", "drive_x.accel_limit=0.25", "drive_y.speed_limit=1.2",
            "drive_y.accel_limit=0.25"]
NO_GUST = ["wind.gust_speed=0"]


def _scenario(changes, controller="planned", duration=24.0):
    return load_scenario("realistic", changes + [f"controller.name={controller}", f"sim.duration={duration}"])


def _planned(sc):
    """The planned controller's design for ``sc`` ({axis: tracker}) and the
    planner's optimum of the move (the binding axis's), s, at its default
    fractions. The design is what ``simulate(sc)`` makes itself: handed to
    ``simulate(sc, controller=laws)`` the run is the same, and the plans
    (IPOPT, some CPU seconds each) are solved once, not once for T_opt and
    again for the run."""
    laws = controllers_for(sc.with_controller("planned"))
    return laws, max(law.plan.optimum for law in laws.values())


def _t_opt(sc) -> float:
    """The planner's optimum of the move (the binding axis's), s, at the planned controller's default fractions."""
    return _planned(sc)[1]


@pytest.mark.slow
@pytest.mark.parametrize("change", [["reference.y=11"], ["reference.y=6"], ["hoist.target_length=8"]])
def test_row_plans_and_arrives(change):
    # Refused before (exit 2: end sway 24.3 / 18.9 / 4.32 mm). Now planned,
    # the tracker on MuJoCo with the gust: +/- 50 mm at 18.56 / 18.48 /
    # 18.18 s, residual sway 8.0 / 8.8 / 19.0 mm (the gust's, 10-18 s).
    result = crane_mj.simulate(_scenario(change))
    p = result.metrics["payload"]
    assert p["time_to_50mm"] is not None and p["time_to_50mm"] < 19.0
    assert p["residual_sway_mm"] <= 20.0


@pytest.mark.slow
def test_x5_the_binding_y_axis_sets_the_arrival():
    # x = 5 m: y binds. Before, 17.18 s against y's own optimum of about
    # 11.4 s (1.5x). Now both axes arrive at y's own minimum time (x at the
    # least squared force), and without the gust the tracker is within 50 mm
    # before it (the payload enters the band before coming to rest): 10.77 s
    # of 12.10 s measured. (With the gust, 10-18 s across y, the payload is
    # pushed out again after arrival: 17.06 s, the disturbance, not the plan.)
    sc = _scenario(["reference.x=5"] + NO_GUST, duration=16.0)
    rails = travel_limits(build_model(plant_from_scenario(sc)))
    # Both axes' plans (plan_axes at the planned design's fractions) read from the design the run
    # then uses, not planned a second time; y's own fastest plan at the same fractions.
    laws = controllers_for(sc)
    plans = {axis: law.plan for axis, law in laws.items()}
    own_y = plan_axis(sc, "y", rails, PLAN_FORCE_FRACTION, PLAN_SPEED_FRACTION).optimum
    assert plans["x"].arrival <= 1.05 * own_y and plans["y"].arrival <= 1.05 * own_y
    assert plans["x"].objective == "effort" and plans["x"].optimum < own_y
    p = crane_mj.simulate(sc, controller=laws).metrics["payload"]
    assert p["time_to_50mm"] <= 1.05 * own_y and p["residual_sway_mm"] <= 20.0


@pytest.mark.slow
def test_held_out_crane_without_gust_within_its_optimum():
    # T_opt 15.80 s (x binds; y arrives with it). Issue target <= 1.02 T_opt
    # without gust: planned 14.14 s (0.895x), MPC 14.31 s (0.906x), residual
    # sway 1.4 / 11.8 mm (the payload is within the band before rest).
    sc = _scenario(HELD_OUT + NO_GUST, duration=20.0)
    laws, t_opt = _planned(sc)
    assert 15.0 < t_opt < 16.5
    for name, controller in (("planned", laws), ("mpc", None)):
        p = crane_mj.simulate(sc.with_controller(name), controller=controller).metrics["payload"]
        assert p["time_to_50mm"] <= 1.02 * t_opt, name
        assert p["residual_sway_mm"] <= 20.0, name


@pytest.mark.slow
def test_held_out_crane_with_gust_mpc_within_target():
    # With the gust: the MPC (the payload observer's force, predicted on at
    # its rate for 1 s) 14.32 s, 0.906x T_opt, residual 12.0 mm: within the
    # issue's 1.05x (before the observer, the prediction gap's estimate:
    # 14.24 s, 15.9 mm; on light payloads it missed, see docs/planning.md).
    sc = _scenario(HELD_OUT, controller="mpc", duration=22.0)
    p = crane_mj.simulate(sc).metrics["payload"]
    assert p["time_to_50mm"] <= 1.05 * _t_opt(sc) and p["residual_sway_mm"] <= 20.0


@pytest.mark.slow
def test_held_out_crane_with_gust_planned_within_target():
    # The payload observer's shift holds the payload, not the trolley, on the
    # plan: 14.15 s, 0.895x T_opt, residual 8.7 mm. Without it
    # (payload_observer = 0) the gust pushes the payload 72 mm past the goal:
    # 16.94 s, 1.07x, beyond the 1.05x.
    sc = _scenario(HELD_OUT, duration=22.0)
    laws, t_opt = _planned(sc)
    p = crane_mj.simulate(sc, controller=laws).metrics["payload"]
    assert p["residual_sway_mm"] <= 20.0
    assert p["time_to_50mm"] <= 1.05 * t_opt
    off = crane_mj.simulate(_scenario(HELD_OUT + ["controller.payload_observer=0"], duration=22.0)).metrics["payload"]
    assert off["time_to_50mm"] > 1.05 * t_opt


@pytest.mark.slow
@pytest.mark.filterwarnings("ignore:hoist.start:UserWarning", "ignore:wind.gust_start:UserWarning")
def test_a_design_failure_in_compare_leaves_the_other_rows(tmp_path):
    # The planner cannot move x when its force share (0.85 of 76.8 kN) does
    # not overcome the slide friction (80 kN here): planned and MPC are
    # "design failed" rows, LQR runs (and stays stuck), exit status 0.
    from crane_mj.analysis import compare

    sc = load_scenario("realistic", ["sim.duration=2", "friction.coulomb_x=80000"])
    runs = compare.compare(sc, tmp_path / "out", jobs=1, progress=False, controllers=("lqr", "planned", "mpc", "nmpc"))
    assert "does not overcome the slide friction" in runs["planned/none"]["design_failed"]
    assert "design_failed" in runs["mpc/none"] and "design_failed" in runs["nmpc/none"]
    assert runs["lqr/none"]["payload"]["max_sway_mm"] > 0 and "design_failed" not in runs["lqr/none"]
    report = (tmp_path / "out" / "report.md").read_text()
    assert "Could not be designed (the other controllers ran)" in report
    stored = json.loads((tmp_path / "out" / "metrics.json").read_text())
    assert set(stored["runs"]) >= {"lqr/none", "lqr/zvd", "planned/none", "mpc/none"}
