"""The MJCF crane against the analytic model and against physics."""

import json

import mujoco
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from crane_mj.analytic import axis_matrices, nonlinear_rhs, pendulum_frequency, total_energy
from crane_mj.linearize import cross_coupling, linearize_model
from crane_mj.model import SCENE_XML, CraneState, build_model, load_spec
from crane_mj import thesis
from crane_mj.params import CraneParams

PARAM_SETS = {
    "table-3.1": CraneParams(),
    "30t-on-6m": CraneParams(payload_mass=30_000, rope_length=6.0),
    "5t-on-20m": CraneParams(payload_mass=5_000, rope_length=20.0),
    "light-bridge": CraneParams(bridge_mass=60_000),
    "moon": CraneParams(gravity=1.62, trolley_mass=25_000),
}


def _no_warnings(data):
    return all(w.number == 0 for w in data.warning)


def test_compiles_with_pinned_sizes_and_names():
    m = build_model()
    assert (m.nq, m.nv, m.nu) == (4, 4, 2)
    for name in ("bridge_x", "trolley_y", "sway_x", "sway_y"):
        assert m.joint(name).id >= 0
    assert m.jnt_type[m.joint("bridge_x").id] == mujoco.mjtJoint.mjJNT_SLIDE
    assert m.jnt_type[m.joint("sway_x").id] == mujoco.mjtJoint.mjJNT_HINGE
    for name in ("drive_x", "drive_y"):
        act = m.actuator(name)
        assert act.gear[0] == 1.0
        assert m.actuator_trntype[act.id] == mujoco.mjtTrn.mjTRN_JOINT
    for name in ("x", "x_dot", "y", "y_dot", "theta_x", "theta_x_dot", "theta_y", "theta_y_dot", "payload_pos"):
        assert m.sensor(name).id >= 0
    for name in ("overview", "follow"):
        assert m.camera(name).id >= 0
    for name in ("pivot", "payload"):
        assert m.site(name).id >= 0
    assert m.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
    assert m.opt.timestep == 0.001
    assert m.vis.global_.offwidth >= 1280 and m.vis.global_.offheight >= 720
    # Nothing collides: every geom has contype = conaffinity = 0.
    assert not m.geom_contype.any() and not m.geom_conaffinity.any()


def test_steps_30_s_without_warnings_under_drive():
    m = build_model()
    d = mujoco.MjData(m)
    d.ctrl[:] = [2e4, -5e3]
    mujoco.mj_step(m, d, nstep=30_000)
    assert _no_warnings(d)
    assert np.isfinite(d.qpos).all()
    assert d.time == pytest.approx(30.0)


def test_sensors_read_the_named_state():
    m = build_model()
    d = mujoco.MjData(m)
    st = CraneState(m, d)
    st.set_generalized([1.0, -2.0, 0.1, -0.2, 0.3, 0.4, 0.5, 0.6])
    mujoco.mj_forward(m, d)
    assert d.sensor("x").data[0] == 1.0 and d.sensor("theta_y_dot").data[0] == 0.6
    np.testing.assert_array_equal(st.axis_state("x"), [1.0, 0.3, 0.1, 0.5])
    np.testing.assert_array_equal(st.axis_state("y"), [-2.0, 0.4, -0.2, 0.6])


@pytest.mark.parametrize("angles", [(0.3, -0.2), (-1.0, 0.7), (0.0, 1.2)])
def test_payload_position_is_thesis_eq_3_1(angles):
    p = CraneParams(rope_length=7.5)
    m = build_model(p)
    d = mujoco.MjData(m)
    st = CraneState(m, d)
    st.set_generalized([0.0, 0.0, *angles, 0, 0, 0, 0])
    mujoco.mj_forward(m, d)
    a, b = angles
    l = p.rope_length
    expected = [l * np.sin(a), l * np.cos(a) * np.sin(b), -l * np.cos(a) * np.cos(b)]
    np.testing.assert_allclose(st.payload_position() - st.pivot_position(), expected, atol=1e-12)


@pytest.mark.parametrize("name", list(PARAM_SETS))
def test_fd_linearisation_equals_analytic(name):
    params = PARAM_SETS[name]
    lin = linearize_model(build_model(params))
    for axis in ("x", "y"):
        A, B = axis_matrices(params, axis)
        Am, Bm = lin[axis]
        # Tolerance from the issue: 1e-4 relative or 1e-9 absolute per entry.
        np.testing.assert_allclose(Am, A, rtol=1e-4, atol=1e-9)
        np.testing.assert_allclose(Bm, B, rtol=1e-4, atol=1e-9)
    assert cross_coupling(build_model(params)) < 1e-9


def test_analytic_matrices_match_thesis_numbers():
    # The thesis prints 4 digits: A rounded (tolerance half a unit of the last
    # digit), B truncated (tolerance one unit of the last digit).
    for axis, printed in thesis.LINEAR_MODEL.items():
        A, B = axis_matrices(CraneParams(), axis)
        assert A[1, 2] == pytest.approx(printed["A12"], abs=5e-5)
        assert A[3, 2] == pytest.approx(printed["A32"], abs=5e-5)
        unit = 10 ** (np.floor(np.log10(abs(printed["B1"]))) - 3)
        assert abs(B[1, 0] - printed["B1"]) <= unit
        assert abs(B[3, 0] - printed["B3"]) <= unit  # printed with the same exponent


def _free_swing(params, s0, seconds):
    m = build_model(params)
    d = mujoco.MjData(m)
    st = CraneState(m, d)
    st.set_generalized(s0)
    mujoco.mj_forward(m, d)
    n = int(round(seconds / params.timestep))
    traj = np.empty((n + 1, 8))
    traj[0] = st.generalized()
    for i in range(n):
        mujoco.mj_step(m, d)
        traj[i + 1] = st.generalized()
    assert _no_warnings(d)
    return np.arange(n + 1) * params.timestep, traj, m, d


def test_free_swing_follows_exact_nonlinear_equations():
    params = CraneParams()
    s0 = np.zeros(8)
    s0[2], s0[3] = np.deg2rad(20.0), np.deg2rad(10.0)
    t, traj, _, _ = _free_swing(params, s0, 20.0)
    sol = solve_ivp(nonlinear_rhs, (0, t[-1]), s0, t_eval=t, args=(params,), method="DOP853", rtol=1e-12, atol=1e-12)
    # Tolerance from the issue: 1e-6 m and rad over 20 s (RK4's error at 1 ms is ~1e-11).
    np.testing.assert_allclose(traj[:, :4], sol.y[:4].T, atol=1e-6, rtol=0)
    # The swing is genuinely large and 3D (not a trivially small motion).
    assert np.abs(traj[:, 0]).max() > 0.1 and np.abs(traj[:, 3]).max() > 0.1


@pytest.mark.parametrize("axis", ["x", "y"])
def test_small_angle_frequency_matches_linear_model(axis):
    params = CraneParams()
    s0 = np.zeros(8)
    s0[2 if axis == "x" else 3] = np.deg2rad(0.05)
    omega = pendulum_frequency(params, axis)
    period = 2 * np.pi / omega
    t, traj, _, _ = _free_swing(params, s0, 5 * period + 1.0)
    angle = traj[:, 2 if axis == "x" else 3]
    # Downward zero crossings, linearly interpolated; the period is their spacing.
    idx = np.nonzero((angle[:-1] > 0) & (angle[1:] <= 0))[0]
    crossings = t[idx] + angle[idx] / (angle[idx] - angle[idx + 1]) * (t[idx + 1] - t[idx])
    measured = 2 * np.pi / np.mean(np.diff(crossings))
    # Issue tolerance 0.1 %; the 0.05 deg amplitude shifts the frequency by ~1e-7.
    assert measured == pytest.approx(omega, rel=1e-3)


def test_energy_is_conserved_over_60_s():
    params = CraneParams()
    s0 = np.zeros(8)
    s0[2], s0[3], s0[4], s0[5] = np.deg2rad(15.0), np.deg2rad(-8.0), 0.4, -0.3
    t, traj, m, d = _free_swing(params, s0, 60.0)
    e = np.array([total_energy(params, s) for s in traj[::100]])
    scale = abs(e[0])
    # Issue tolerance: 1e-6 relative, with RK4 at 1 ms.
    assert np.abs(e - e[0]).max() / scale < 1e-6
    # MuJoCo's own energy bookkeeping agrees with ours up to a constant offset
    # (the bridge and trolley's heights).
    m.opt.enableflags |= mujoco.mjtEnableBit.mjENBL_ENERGY
    mujoco.mj_forward(m, d)
    st = CraneState(m, d)
    offset = 9.81 * (params.bridge_mass * d.xipos[m.body("bridge").id][2] + params.trolley_mass * d.xipos[m.body("trolley").id][2])
    offset += params.payload_mass * 9.81 * st.pivot_position()[2]
    assert sum(d.energy) - offset == pytest.approx(total_energy(params, st.generalized()), rel=1e-9)


def test_parameter_change_reaches_compiled_model():
    params = CraneParams(payload_mass=30_000, rope_length=6.0)
    m = build_model(params)
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    assert m.body("payload").mass[0] == 30_000
    assert m.body("bridge").mass[0] == 200_000 and m.body("trolley").mass[0] == 40_000
    np.testing.assert_allclose(m.body("payload").ipos, [0, 0, -6.0])
    pivot = d.site("pivot").xpos
    assert d.site("payload").xpos[2] == pytest.approx(pivot[2] - 6.0)
    assert d.geom("container").xpos[2] == pytest.approx(pivot[2] - 6.0)
    rope = m.geom("rope")
    assert 2 * rope.size[1] == pytest.approx(6.0 - 1.4)  # rope visual ends at the spreader
    # The one asset file is unchanged: a fresh spec still holds Table 3.1.
    assert load_spec(SCENE_XML).body("payload").mass == 16_000


@pytest.mark.parametrize(
    "field, value",
    [("payload_mass", 0.0), ("bridge_mass", -1.0), ("rope_length", float("nan")), ("timestep", 0.0), ("gravity", float("inf"))],
)
def test_invalid_parameters_name_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        CraneParams(**{field: value})


def test_linearize_command(tmp_path, capsys):
    from crane_mj.cli import main

    out = tmp_path / "lin.json"
    assert main(["linearize", "--set", "crane.payload_mass=30000", "--set", "crane.rope_length=6", "--json", str(out)]) == 0
    doc = json.loads(out.read_text())
    params = CraneParams(payload_mass=30_000, rope_length=6.0)
    for axis in ("x", "y"):
        A, B = axis_matrices(params, axis)
        np.testing.assert_allclose(doc["analytic"][axis]["A"], A)
        np.testing.assert_allclose(doc["mujoco"][axis]["B"], B, rtol=1e-4, atol=1e-9)
    assert "largest |difference|" in capsys.readouterr().out


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["linearize", "--set", "crane.payload_mass=-5"], "crane.payload_mass"),
        (["linearize", "--set", "crane.mass=5"], "crane.mass"),
        (["linearize", "--set", "sim.duration=5"], "sim"),
        (["linearize", "--set", "crane.rope_length=long"], "crane.rope_length"),
        (["linearize", "--axis", "z"], "--axis"),
    ],
)
def test_linearize_rejects_bad_input(argv, needle, capsys, tmp_path):
    from crane_mj.cli import main

    out = tmp_path / "never.json"
    assert main(argv + ["--json", str(out)]) == 2
    err = capsys.readouterr().err
    assert needle in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert not out.exists()
