"""`crane-mj sweep`: specs, cases, the model cache, engines, resume, failures.

Sweeps here are short (3 s runs): what is tested is the machinery, and the
physics it records is checked against closed forms where it reaches one.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pyarrow.parquet as pq
import pytest

from crane_mj.analysis import sweep, sweep_engines, sweep_report
from crane_mj.analysis.simulate import simulate
from crane_mj.cli import main
from crane_mj.errors import UsageError
from crane_mj.plant import plant_from_scenario
from crane_mj.scenario import load_scenario

SHORT = ["--set", "sim.duration=3", "--quiet"]


def _sweep(out, *args) -> int:
    return main(["sweep", *args, *SHORT, "--out", str(out)])


def _table(out) -> list[dict]:
    """The result table without the columns that differ between runs (wall time)."""
    return pq.read_table(out / "results.parquet").drop_columns(list(sweep_report.UNREPEATABLE)).to_pylist()


# -- specs -------------------------------------------------------------------------

def test_grid_range_is_evenly_spaced_with_exact_ends():
    v = sweep.parse_vary("crane.payload_mass=2000:40000:12")
    assert v.key == "crane.payload_mass" and len(v.values) == 12
    assert v.values[0] == 2000.0 and v.values[-1] == 40000.0  # the ends exactly, not 39999.99999999999
    np.testing.assert_allclose(np.diff(v.values), (40000 - 2000) / 11, rtol=1e-12)  # rounding of k * step only
    assert sweep.parse_vary("disturbance.seed=0:8:5").values == (0, 2, 4, 6, 8)  # whole steps stay integers
    assert sweep.parse_vary("sim.integrator=RK4,Euler").values == ("RK4", "Euler")
    assert sweep.parse_vary("controller.Q=[[1, 2, 3, 4], [5, 6, 7, 8]]").values == ((1, 2, 3, 4), (5, 6, 7, 8))
    assert sweep.parse_vary("crane.rope_length=3:20", "sobol").bounds == (3.0, 20.0)


@pytest.mark.parametrize("spec, says", [
    ("crane.foo=1:2:3", "unknown key crane.foo"),
    ("cran.payload_mass=1:2:3", "unknown section"),
    ("crane.payload_mass=1000:2000:0", "the range is empty"),
    ("crane.payload_mass=1000:1000:3", "the range is empty"),
    ("crane.payload_mass=", "no values"),
    ("crane.payload_mass=a:2000:3", "LO must be a number"),
    ("crane.payload_mass=1000:2000:2.5", "COUNT must be a whole number"),
    ("crane.payload_mass=1000:2000", "a grid range is LO:HI:COUNT"),
    ("crane.payload_mass=heavy", "must be a number"),
    ("crane.payload_mass=-5,1000", "must be positive"),
    ("payload_mass", "expected SECTION.KEY=VALUES"),
])
def test_bad_vary_is_one_line_exit_2_before_anything_runs(tmp_path, capsys, spec, says):
    out = tmp_path / "sweep"
    assert _sweep(out, "--vary", spec) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("crane-mj: error: --vary ") and says in err, err
    assert not out.exists()  # refused before the first case


@pytest.mark.parametrize("args, says", [
    (["--vary", "crane.payload_mass=1000:2000:2", "--samples", "4"], "--samples is for"),
    (["--vary", "crane.payload_mass=1000:2000", "--method", "sobol"], "needs --samples"),
    (["--vary", "crane.payload_mass=1000,2000", "--controllers", "lqr,pid"], "--controllers: unknown controller 'pid'"),
    (["--vary", "crane.payload_mass=1000,2000", "--vary", "crane.payload_mass=3000,4000"], "given twice"),
    (["--vary", "crane.payload_mass=1000,2000", "--vary", "controller.phi=0.01,0.02", "--controllers", "lqr"],
     "not an option of controller 'lqr'"),
    (["--vary", "crane.payload_mass=1000,2000", "--axes", "crane.payload_mass,crane.rope_length"], "--axes crane.rope_length"),
    (["--vary", "crane.payload_mass=1000,2000", "--engine", "ray"], "--engine must be one of local, dask"),
    (["--vary", "crane.payload_mass=1000,2000", "--address", "tcp://127.0.0.1:1"], "use it with --engine dask"),
])
def test_bad_sweep_options_are_one_line_exit_2(tmp_path, capsys, args, says):
    assert _sweep(tmp_path / "sweep", *args) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and says in err, err


def test_cases_are_the_product_in_order_with_the_values_and_the_design_kept():
    plan = sweep.plan_sweep("scripts/scenarios/atlas.toml", ["sim.duration=3"],
                            ["crane.payload_mass=2000:40000:3", "crane.rope_length=3,20"],
                            controllers=["lqr", "smc-boundary"])
    assert len(plan.cases) == 3 * 2 * 2
    first = [(c.values["crane.payload_mass"], c.values["crane.rope_length"], c.controller) for c in plan.cases[:5]]
    assert first == [(2000.0, 3, "lqr"), (2000.0, 3, "smc-boundary"), (2000.0, 20, "lqr"), (2000.0, 20, "smc-boundary"),
                     (21000.0, 3, "lqr")]  # the first --vary outermost, the controllers innermost
    for c in plan.cases:
        sc = c.scenario
        assert (sc.crane.payload_mass, sc.crane.rope_length, sc.controller.name) == (
            c.values["crane.payload_mass"], c.values["crane.rope_length"], c.controller)
        # Designed at the nominal crane whatever the simulated one.
        assert (sc.design_params().payload_mass, sc.design_params().rope_length) == (16000.0, 10.0)
        assert sc.sim.duration == 3.0
    assert len({c.key for c in plan.cases}) == len(plan.cases)
    # A design option varies with the controllers that have it.
    phi = sweep.plan_sweep(None, (), ["controller.phi=0.01,0.02"], controllers=["smc-boundary"])
    assert [c.scenario.controller.phi for c in phi.cases] == [0.01, 0.02]


def test_design_rope_length_designs_on_that_rope():
    from crane_mj.sim.run import controllers_for

    sc = load_scenario(None, ["crane.rope_length=4", "controller.design_rope_length=10"])
    nominal = load_scenario(None, ["crane.rope_length=10"])
    x = np.array([0.3, -0.1, 0.02, 0.01])
    assert controllers_for(sc)["x"](0.0, x, 1.0, 4.0) == controllers_for(nominal)["x"](0.0, x, 1.0, 10.0)
    with pytest.raises(UsageError, match="design_rope_length cannot be combined"):
        load_scenario(None, ["controller.schedule=rope", "controller.design_rope_length=10"])


@pytest.mark.parametrize("method", ["random", "sobol", "lhs"])
def test_sampled_points_lie_in_the_box_and_repeat_with_the_seed(method):
    specs = ["crane.payload_mass=2000:40000", "crane.rope_length=3:20"]
    a = sweep.plan_sweep(None, (), specs, method=method, samples=16, seed=3)
    b = sweep.plan_sweep(None, (), specs, method=method, samples=16, seed=3)
    c = sweep.plan_sweep(None, (), specs, method=method, samples=16, seed=4)
    pts = np.array([[k.values["crane.payload_mass"], k.values["crane.rope_length"]] for k in a.cases])
    assert len(pts) == 16 and (pts[:, 0] >= 2000).all() and (pts[:, 0] <= 40000).all()
    assert (pts[:, 1] >= 3).all() and (pts[:, 1] <= 20).all()
    assert [k.values for k in a.cases] == [k.values for k in b.cases] != [k.values for k in c.cases]
    if method == "lhs":  # a Latin hypercube: one point in each of the 16 strata of each key
        for col, (lo, hi) in zip(pts.T, ((2000, 40000), (3, 20))):
            assert sorted(np.floor((col - lo) / (hi - lo) * 16).astype(int)) == list(range(16))


# -- the model cache -----------------------------------------------------------------

def test_cached_model_is_compiled_once_per_plant_and_is_that_plant():
    plan = sweep.plan_sweep(None, ["sim.duration=2"], ["crane.payload_mass=8000,24000"], controllers=["lqr", "smc-boundary"])
    groups = sweep_engines.group_cases(plan.cases, jobs=1)
    assert [[c.index for c in g] for g in groups] == [[0, 1], [2, 3]]  # one group per payload (plant)
    before = sweep_engines.models_compiled()
    outcomes = [o for g in groups for o in sweep_engines.run_group([c.scenario for c in g])]
    assert sweep_engines.models_compiled() - before == 2  # two plants, four runs
    for case in plan.cases:
        model = sweep_engines.cached_model(plant_from_scenario(case.scenario))
        assert model.body("payload").mass[0] == case.scenario.crane.payload_mass  # the key has every compiled value
    assert sweep_engines.models_compiled() - before == 2
    for case, outcome in zip(plan.cases, outcomes):  # the same figures as a run that compiles its own model
        alone = simulate(case.scenario).metrics
        assert outcome["payload.max_sway_mm"] == alone["payload"]["max_sway_mm"]
        assert outcome["x.mse"] == alone["x"]["mse"]
    assert outcomes[0]["x.mse"] != outcomes[2]["x.mse"]  # the payload reached the model
    assert set(sweep_engines.METRIC_COLUMNS) == set(outcomes[0]) - {"status", "diverged_time", "cause", "wall_s"}


# -- whole sweeps --------------------------------------------------------------------

VARY = ["--vary", "crane.payload_mass=4000,20000,36000", "--controllers", "lqr,lqr-smc"]


@pytest.fixture(scope="module")
def local_table(tmp_path_factory):
    """The table of the VARY sweep on the local engine with --jobs 1."""
    out = tmp_path_factory.mktemp("sweep") / "one"
    assert _sweep(out, *VARY, "--jobs", "1") == 0
    return _table(out)


def test_jobs_1_and_2_give_the_same_table_and_resume_reproduces_it(tmp_path, local_table):
    two, resumed = tmp_path / "two", tmp_path / "resumed"
    assert len(local_table) == 6 and [r["case"] for r in local_table] == list(range(6))
    assert _sweep(two, *VARY, "--jobs", "2") == 0
    assert _table(two) == local_table
    # Interrupted after the first two payloads: a sweep of those alone stores
    # them; the whole sweep then runs only the third and gives the same table.
    assert _sweep(resumed, "--vary", "crane.payload_mass=4000,20000", "--controllers", "lqr,lqr-smc") == 0
    first = pq.read_table(resumed / "results.parquet").to_pylist()
    assert len(list((resumed / "cases").glob("*.json"))) == 4
    assert _sweep(resumed, *VARY) == 0
    assert _table(resumed) == local_table
    again = pq.read_table(resumed / "results.parquet").to_pylist()
    assert [r["wall_s"] for r in again[:4]] == [r["wall_s"] for r in first]  # read back, not run again
    report = (resumed / "report.md").read_text()
    assert "2 run now" in report and "4 kept from an earlier run" in report
    assert "RK4 at 0.001 s steps" in report  # the integrator is named


def test_a_sweep_killed_midway_resumes_to_the_uninterrupted_table(tmp_path):
    import signal
    import subprocess
    import sys
    import time

    args = ["sweep", "--vary", "crane.payload_mass=2000:40000:12", "--set", "sim.duration=6", "--jobs", "1"]
    whole, killed = tmp_path / "whole", tmp_path / "killed"
    assert main([*args, "--quiet", "--out", str(whole)]) == 0
    proc = subprocess.Popen([sys.executable, "-m", "crane_mj", *args, "--out", str(killed)], stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        deadline = time.monotonic() + 60
        while len(list((killed / "cases").glob("*.json"))) < 2:  # a few cases in: interrupt it
            assert proc.poll() is None and time.monotonic() < deadline
            time.sleep(0.01)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 130 and err.decode().splitlines()[-1] == "crane-mj: interrupted"
    stored = list((killed / "cases").glob("*.json"))
    assert 2 <= len(stored) < 12 and not (killed / "results.parquet").exists()
    assert all(json.loads(p.read_text())["outcome"]["status"] == "ok" for p in stored)  # each whole
    assert main([*args, "--quiet", "--out", str(killed)]) == 0
    assert _table(killed) == _table(whole)
    assert f"{12 - len(stored)} run now" in (killed / "report.md").read_text()


def test_a_diverging_case_and_one_that_raises_are_rows(tmp_path):
    out = tmp_path / "sweep"
    # The 1 m step swings the payload 0.74 deg (129 mm on 10 m): a 0.5 deg limit is passed. A set
    # point 1e5 m away is beyond the runway: the run refuses it (UsageError) before its first step.
    assert _sweep(out, "--set", "sim.max_sway_deg=0.5", "--vary", "reference.x=1,100000,2") == 0
    diverged, raised, other = pq.read_table(out / "results.parquet").to_pylist()
    for r in (diverged, other):
        assert r["status"] == "diverged" and r["failure"] == "diverged"
        assert 0 < r["diverged_time"] < 3 and "sway" in r["cause"]
        assert r["payload.time_to_50mm"] is None
    assert diverged["diverged_time"] > other["diverged_time"]  # the 2 m step swings sooner past the limit
    assert raised["status"] == "error" and raised["cause"].startswith("UsageError: ") and "runway" in raised["cause"]
    # A divergence is kept for a rerun; an exception is tried again.
    kept = [json.loads(p.read_text())["outcome"]["status"] for p in (out / "cases").glob("*.json")]
    assert kept == ["diverged", "diverged"]
    report = (out / "report.md").read_text()
    assert "2 diverged, 1 raised" in report and "runway" in report


def test_drive_demand_against_its_limit(tmp_path):
    out = tmp_path / "sweep"
    assert _sweep(out, "--vary", "drive_x.force_limit=20000,1e6") == 0
    rows = pq.read_table(out / "results.parquet").to_pylist()
    # At t = 0 LQR asks K_x * 1 m; with A's first column zero the Riccati
    # equation's (1,1) entry gives K_x = sqrt(Q_x / R) exactly (thesis Q_x = 5e8, R = 0.1).
    k_x = math.sqrt(5e8 / 0.1)
    for r in rows:
        assert r["x.force_demand_peak"] == pytest.approx(k_x, rel=1e-9)  # the Riccati solver's rounding
    low, high = rows
    assert low["x.force_limit"] == 20000 and low["x.u_peak"] == pytest.approx(20000, rel=1e-12)  # clipped by MuJoCo
    assert low["failure"] in ("never within 50 mm", "drive limit")
    assert sweep_report.failure_of({**low, "payload.time_to_50mm": 5.0}) == "drive limit"
    assert sweep_report.failure_of({**high, "payload.time_to_50mm": 5.0}) is None


def test_buyer_summary_counts_the_envelope():
    def r(ctrl, status="ok", t50=5.0, demand=1.0, limit=None):
        o = {"status": status, "payload.time_to_50mm": t50 if status == "ok" else None, "x.force_demand_peak": demand,
             "x.force_limit": limit, "y.force_demand_peak": 0.0, "y.force_limit": None}
        return {"controller": ctrl, "meets_50mm": status == "ok" and o["payload.time_to_50mm"] is not None,
                "failure": sweep_report.failure_of(o), **o}

    rows = [r("lqr"), r("lqr", t50=None), r("lqr", "diverged"), r("lqr", t50=7.0, demand=2.0, limit=1.0), r("smc-boundary")]
    plan = sweep.plan_sweep(None, (), ["crane.payload_mass=1000,2000"])
    lqr, smc = sweep_report.summary(plan, rows)
    assert (lqr["cases"], lqr["meets_50mm"], lqr["no_failure"]) == (4, 2, 1)
    assert (lqr["diverged"], lqr["never within 50 mm"], lqr["drive limit"]) == (1, 1, 1)
    assert (lqr["median_time_to_50mm"], lqr["worst_time_to_50mm"]) == (6.0, 7.0)
    assert (smc["cases"], smc["meets_50mm"], smc["no_failure"]) == (1, 1, 1)


def test_csv_holds_the_parquet_rows(tmp_path):
    import csv

    out = tmp_path / "sweep"
    assert _sweep(out, "--vary", "crane.rope_length=5,12", "--vary", "crane.payload_mass=8000,16000") == 0
    table = pq.read_table(out / "results.parquet")
    with open(out / "results.csv", newline="") as f:
        lines = list(csv.reader(f))
    assert lines[0] == table.column_names
    for cells, r in zip(lines[1:], table.to_pylist()):
        for name, cell in zip(lines[0], cells):
            v = r[name]
            if v is None:
                assert cell == ""
            elif isinstance(v, float):
                assert float(cell) == v  # repr: the float itself
    for name in ("heatmap_time_to_50mm.png", "heatmap_residual_sway.png", "heatmap_peak_force.png", "heatmap_chattering.png"):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_dask_cluster_gives_the_local_table(tmp_path, local_table):
    distributed = pytest.importorskip("distributed")
    # One worker thread in this process: light, and the address path a real cluster takes.
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None) as cluster:
        assert _sweep(tmp_path / "dask", *VARY, "--engine", "dask", "--address", cluster.scheduler_address) == 0
    assert _table(tmp_path / "dask") == local_table


def test_dask_missing_names_the_extra(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(__import__("sys").modules, "distributed", None)  # import distributed raises ImportError
    assert _sweep(tmp_path / "sweep", "--vary", "crane.payload_mass=1000,2000", "--engine", "dask") == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "crane-mj[cluster]" in err
