"""A 20-case subset of the planner's envelope (scripts/bench_planning.py):
the first 20 of its Sobol sample (seed 0), each planned and run with the
planned tracker ("rest", "band") and the MPC.

The subset itself (60 designs and runs, 10-60 minutes on 2 cores) runs only
with ``CRANE_MJ_ENVELOPE=1`` set: it is the planner's acceptance check, not
part of the suite's few minutes; the sample's coverage and the summary's
arithmetic are checked always."""

from __future__ import annotations

import importlib.util
import os
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "bench_planning.py"


def _bench():
    spec = importlib.util.spec_from_file_location("bench_planning", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_sample_spans_the_envelope():
    bench = _bench()
    cases = bench.sample_cases(200, 0)
    assert cases[:20] == bench.sample_cases(20, 0)  # the subset is the bench's first 20 cases
    for key, lo, hi in (("x", 2, 40), ("y", 0, 15), ("rope", 4, 20), ("payload_t", 2, 40), ("speed_x", 0.5, 2.5),
                        ("accel_y", 0.1, 0.6)):
        values = [c[key] for c in cases]
        assert lo <= min(values) < lo + 0.05 * (hi - lo) and hi - 0.05 * (hi - lo) < max(values) <= hi, key
    hoisted = [c["hoist_to"] / c["rope"] for c in cases if c["hoist_to"] is not None]
    assert 0.25 < 1 - len(hoisted) / len(cases) < 0.35 and min(hoisted) < 0.45 and max(hoisted) > 1.1
    assert 0.4 < sum(c["gust"] for c in cases) / 200 < 0.6 and 0.4 < sum(c["friction"] for c in cases) / 200 < 0.6
    sc = bench.scenario(cases[1], "planned-band")
    assert sc.controller.plan_objective == "band" and sc.crane.rope_length == cases[1]["rope"]
    assert sc.wind.gust_speed == 0 and sc.friction.coulomb_x == 0  # case 1: no gust, no friction


@pytest.mark.slow
@pytest.mark.skipif(os.environ.get("CRANE_MJ_ENVELOPE") != "1",
                    reason="the 20-case envelope runs 10-60 minutes: set CRANE_MJ_ENVELOPE=1")
def test_envelope_subset():
    # Every case designed by every controller and within 50 mm by the end.
    # Without the gust the targets hold: <= 20 mm of residual sway,
    # time to 50 mm <= 1.02x T_opt (measured on cases 0-6: 0.86-0.96x for
    # rest and the MPC, the payload entering the band before the crane is at
    # rest; 0.99-1.00x for "band" against its own optimum). With the gust
    # they do not yet: case 5 (9.4 t, a 7 m x 6 m move done at 12 s, the gust
    # from 10 s) ends 34 mm swaying and within 50 mm at 1.6-2.1x: the
    # disturbance rejection of the item 6 is not done for the
    # planned tracker, and the MPC's does not hold a light payload either.
    bench = _bench()
    rows = [bench.run_case(case) for case in bench.sample_cases(20, 0)]
    for row in rows:
        for name in bench.CONTROLLERS:
            r = row[name]
            assert "design_failed" not in r, (row["case"], name, r.get("design_failed"))
            assert r["time_to_50mm"] is not None, (row["case"], name)
            if not row["gust"]:
                assert r["residual_sway_mm"] <= 20.0, (row["case"], name, r["residual_sway_mm"])
                assert bench.ratio(row, name) <= 1.02, (row["case"], name, bench.ratio(row, name))


def _row(case, gust, planned, band, mpc):
    """A finished case: (t_opt, time to 50 mm, residual mm) per controller, or a design failure's reason."""
    row = {"case": case, "x": 10.0, "y": 2.0, "rope": 8.0, "gust": gust}
    for name, v in zip(("planned", "planned-band", "mpc"), (planned, band, mpc)):
        row[name] = {"design_failed": v} if isinstance(v, str) else {
            "t_opt": v[0], "time_to_50mm": v[1], "residual_sway_mm": v[2], "plan_cpu_s": 2.0,
            "plan_wall_per_axis_s": {"x": 1.0, "y": 1.0}, "sim_cpu_s": 3.0, "sim_duration_s": 30.0}
    return row


def test_summary_ratios_targets_and_failures(tmp_path, capsys):
    import json

    bench = _bench()
    rows = [_row(0, False, (10.0, 10.5, 3.0), (9.0, 9.0, 2.0), (10.0, 9.0, 25.0)),
            _row(1, True, (20.0, 20.8, 5.0), (18.0, 19.8, 4.0), "the planner found no move")]
    # The band row is measured against its own optimum; planned and MPC against the rest optimum.
    assert bench.ratio(rows[0], "planned") == pytest.approx(1.05)
    assert bench.ratio(rows[1], "planned-band") == pytest.approx(1.1)
    assert bench.ratio(rows[0], "mpc") == pytest.approx(0.9) and bench.ratio(rows[1], "mpc") is None
    text = bench.summary(rows)
    table = {line.split(" | ")[0].strip("| "): line.split(" | ") for line in text.splitlines() if line.startswith("| ")}
    assert table["planned"][1:3] == ["2/2", "2/2"] and table["mpc"][1] == "1/2"
    assert table["planned"][-3:] == ["1", "0", "0 |"]  # 1.05 > 1.02 without gust; 1.04 <= 1.05 with it
    assert table["planned-band"][-3:] == ["0", "1", "0 |"] and table["mpc"][-1] == "1 |"  # 25 mm > 20 mm
    assert "- case 1 mpc: the planner found no move" in text
    assert "median 1.00 s" in text  # 2 s of planning over 2 moving axes
    out = tmp_path / "bench"
    out.mkdir()
    (out / "cases.jsonl").write_text("".join(json.dumps({**r, **bench.sample_cases(2, 0)[r["case"]]}) + "\n"
                                             for r in rows) + '{"case": 5, "cut sh')
    assert bench.main(["--out", str(out), "--cases", "2", "--report-only"]) == 0
    assert (out / "summary.md").read_text().startswith("2 cases") and (out / "heatmap.png").stat().st_size > 10_000
    assert bench.main(["--out", str(out), "--cases", "0"]) == 2
    assert capsys.readouterr().err.strip().splitlines()[-1] == "bench_planning: --cases and --jobs must be at least 1"
