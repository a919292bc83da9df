"""The MJCF crane against the analytic model (thesis eq. 3.1, 3.6/3.7, the
exact Lagrangian) and against physics.

Every tolerance says what was achieved when it was set and why the margin is
what it is; the achieved figures are deterministic (same MuJoCo, same inputs).
"""

import json

import mujoco
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from crane_mj import thesis
from crane_mj.errors import UsageError
from crane_mj.plant import CraneState, Plant, build_model, plant_from_scenario
from crane_mj.plant.analytic import axis_matrices, nonlinear_rhs, payload_offset, pendulum_frequency, total_energy
from crane_mj.plant.linearize import cross_coupling, linearize_model
from crane_mj.plant.model import load_spec
from crane_mj.scenario import CraneParams, Sim, resolve
from crane_mj.sim import run_scenario

PARAM_SETS = {
    "table-3.1": CraneParams(),
    "30t-on-6m": CraneParams(payload_mass=30_000, rope_length=6.0),
    "5t-on-20m": CraneParams(payload_mass=5_000, rope_length=20.0),
    "light-bridge": CraneParams(bridge_mass=60_000),
    "moon": CraneParams(gravity=1.62, trolley_mass=25_000),
}

# FD linearisation vs eq. 3.6/3.7. Achieved over PARAM_SETS: 3.0e-12 relative
# on the non-zero entries (central differences of qacc with eps = 1e-6 are
# exact for the quadratic-in-eps terms up to rounding), 3.5e-17 on the
# structural zeros of A (entries of A are O(1)). 1e-10 relative is ~30x the
# worst case; 1e-14 absolute is ~300x the zeros' rounding, and 1e-13 of A's
# smallest non-zero entry (A[1,2] = 0.098, moon set, x), so a spurious
# coupling term would still show.
FD_RTOL = 1e-10
FD_ATOL_A = 1e-14


def _no_warnings(data):
    return all(w.number == 0 for w in data.warning)


def test_compiles_with_pinned_sizes_and_names():
    m = build_model()
    assert (m.nq, m.nv, m.nu) == (4, 4, 2)
    for name in ("bridge_x", "trolley_y", "sway_x", "sway_y"):
        assert m.joint(name).id >= 0
    assert m.jnt_type[m.joint("bridge_x").id] == mujoco.mjtJoint.mjJNT_SLIDE
    assert m.jnt_type[m.joint("trolley_y").id] == mujoco.mjtJoint.mjJNT_SLIDE
    assert m.jnt_type[m.joint("sway_x").id] == mujoco.mjtJoint.mjJNT_HINGE
    assert m.jnt_type[m.joint("sway_y").id] == mujoco.mjtJoint.mjJNT_HINGE
    for name in ("drive_x", "drive_y"):
        act = m.actuator(name)
        assert act.gear[0] == 1.0
        assert m.actuator_trntype[act.id] == mujoco.mjtTrn.mjTRN_JOINT
    # The sensors are the trajectory's columns (payload is a 3-vector: payload_x/_y/_z).
    for name in ("x", "x_dot", "y", "y_dot", "theta_x", "theta_x_dot", "theta_y", "theta_y_dot", "payload", "u_x", "u_y"):
        assert m.sensor(name).id >= 0
    assert m.sensor("payload").dim[0] == 3
    for name in ("overview", "follow"):
        assert m.camera(name).id >= 0
    for name in ("pivot", "payload"):
        assert m.site(name).id >= 0
    assert m.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
    assert m.opt.timestep == 0.001
    assert m.vis.global_.offwidth >= 1280 and m.vis.global_.offheight >= 720
    # Nothing collides: every geom has contype = conaffinity = 0.
    assert not m.geom_contype.any() and not m.geom_conaffinity.any()


def test_numerics_reach_the_compiled_model():
    # The timestep and integrator moved from the crane parameters to the plant
    # (and the scenario's sim section): both must land in MjModel.opt.
    m = build_model(Plant(timestep=0.002, integrator="Euler"))
    assert m.opt.timestep == 0.002 and m.opt.integrator == mujoco.mjtIntegrator.mjINT_EULER
    plant = plant_from_scenario(resolve(({"sim": {"timestep": 0.0005, "integrator": "implicitfast"}}, "test")))
    m = build_model(plant)
    assert m.opt.timestep == 0.0005 and m.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    assert tuple(m.opt.gravity) == (0.0, 0.0, -9.81)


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
    np.testing.assert_array_equal(st.generalized(), [1.0, -2.0, 0.1, -0.2, 0.3, 0.4, 0.5, 0.6])
    assert st.sway_angles() == (0.1, -0.2)
    np.testing.assert_array_equal(d.sensor("payload").data, st.payload_position())


# Eq. 3.1 against MuJoCo. Achieved 8.9e-16 m (one rounding of coordinates
# that reach 24.5 m, the pivot's height: one ulp there is 3.6e-15 m); 5e-14 m is
# ~14 ulps there, while any error in the formula's trigonometry is >= 1e-3 m
# at these angles.
EQ31_ATOL = 5e-14


@pytest.mark.parametrize("angles", [(0.3, -0.2), (-1.0, 0.7), (0.5, 1.2)])
def test_payload_site_is_thesis_eq_3_1(angles):
    # Both angles non-zero: with either at zero, eq. 3.1 cannot tell
    # cos(theta_x) sin(theta_y) from sin(theta_y) alone. The slides are off
    # zero so the pivot really has to be subtracted.
    p = CraneParams(rope_length=7.5)
    m = build_model(Plant(crane=p))
    d = mujoco.MjData(m)
    st = CraneState(m, d)
    st.set_generalized([1.5, -2.0, *angles, 0, 0, 0, 0])
    mujoco.mj_forward(m, d)
    got = st.payload_position() - d.site("pivot").xpos
    np.testing.assert_allclose(got, payload_offset(p.rope_length, *angles), rtol=0, atol=EQ31_ATOL)
    # ... and eq. 3.1 written out here, so payload_offset itself is checked too.
    a, b = angles
    l = p.rope_length
    expected = [l * np.sin(a), l * np.cos(a) * np.sin(b), -l * np.cos(a) * np.cos(b)]
    np.testing.assert_allclose(got, expected, rtol=0, atol=EQ31_ATOL)


def test_trajectory_payload_columns_are_eq_3_1_of_the_recorded_angles():
    # A free swing (no controller) from a 3D initial sway: the slides move
    # (the payload pushes them), both angles cross zero now and then.
    sc = resolve(({"controller": {"name": "none"}, "initial": {"sway_x_deg": 12.0, "sway_y_deg": -7.0},
                   "sim": {"duration": 3.0}}, "test"))
    traj = run_scenario(sc)
    c = traj.columns
    both = (np.abs(c["theta_x"]) > 1e-3) & (np.abs(c["theta_y"]) > 1e-3)
    assert both.sum() > 0.9 * len(traj)
    assert np.ptp(c["x"]) > 0.05 and np.ptp(c["y"]) > 0.05  # the pivot moves, so subtracting it matters
    expected = payload_offset(sc.crane.rope_length, c["theta_x"][both], c["theta_y"][both])
    # Achieved 8.9e-16 m (dx, dy) and 5.3e-15 m (z, cancelling the 24.5 m pivot height); see EQ31_ATOL.
    np.testing.assert_allclose(c["payload_dx"][both], expected[0], rtol=0, atol=EQ31_ATOL)
    np.testing.assert_allclose(c["payload_dy"][both], expected[1], rtol=0, atol=EQ31_ATOL)
    np.testing.assert_allclose(c["payload_z"][both] - traj.pivot[2], expected[2], rtol=0, atol=EQ31_ATOL)
    np.testing.assert_array_equal(traj.payload_offset(), np.column_stack([c["payload_dx"], c["payload_dy"]]))


@pytest.mark.parametrize("name", list(PARAM_SETS))
def test_fd_linearisation_equals_analytic(name):
    params = PARAM_SETS[name]
    model = build_model(Plant(crane=params))
    lin = linearize_model(model)
    for axis in ("x", "y"):
        A, B = axis_matrices(params, axis)
        Am, Bm = lin[axis]
        np.testing.assert_allclose(Am, A, rtol=FD_RTOL, atol=FD_ATOL_A)
        # B's zero rows are set, not measured: exactly zero (atol 0).
        np.testing.assert_allclose(Bm, B, rtol=FD_RTOL, atol=0)
    # The axes decouple at rest. Achieved exactly 0.0; 1e-14 as for A's zeros.
    assert cross_coupling(model) < FD_ATOL_A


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


def _free_swing(plant, s0, seconds):
    m = build_model(plant)
    d = mujoco.MjData(m)
    st = CraneState(m, d)
    st.set_generalized(s0)
    mujoco.mj_forward(m, d)
    n = int(round(seconds / plant.timestep))
    traj = np.empty((n + 1, 8))
    traj[0] = st.generalized()
    for i in range(n):
        mujoco.mj_step(m, d)
        traj[i + 1] = st.generalized()
    assert _no_warnings(d)
    return np.arange(n + 1) * plant.timestep, traj, m, d


def test_free_swing_follows_exact_nonlinear_equations():
    params = CraneParams()
    s0 = np.zeros(8)
    s0[2], s0[3] = np.deg2rad(20.0), np.deg2rad(10.0)
    t, traj, _, _ = _free_swing(Plant(crane=params), s0, 20.0)
    sol = solve_ivp(nonlinear_rhs, (0, t[-1]), s0, t_eval=t, args=(params,), method="DOP853", rtol=1e-12, atol=1e-12)
    # Achieved 1.25e-11 (m and rad) over 20 s, 2.1e-11 (m/s, rad/s): RK4's
    # global error at 1 ms plus DOP853's at 1e-12. 1e-9 is ~80x and ~50x that;
    # the spec's figure is 1e-8, the 1e-6.
    np.testing.assert_allclose(traj[:, :4], sol.y[:4].T, atol=1e-9, rtol=0)
    np.testing.assert_allclose(traj[:, 4:], sol.y[4:].T, atol=1e-9, rtol=0)
    # The swing is genuinely large and 3D (not a trivially small motion).
    assert np.abs(traj[:, 0]).max() > 0.1 and np.abs(traj[:, 1]).max() > 0.1 and np.abs(traj[:, 3]).max() > 0.1


@pytest.mark.parametrize("axis", ["x", "y"])
def test_small_angle_frequency_matches_linear_model(axis):
    params = CraneParams()
    s0 = np.zeros(8)
    s0[2 if axis == "x" else 3] = np.deg2rad(0.05)
    omega = pendulum_frequency(params, axis)
    period = 2 * np.pi / omega
    t, traj, _, _ = _free_swing(Plant(crane=params), s0, 5 * period + 1.0)
    angle = traj[:, 2 if axis == "x" else 3]
    # Downward zero crossings, linearly interpolated; the period is their spacing.
    idx = np.nonzero((angle[:-1] > 0) & (angle[1:] <= 0))[0]
    assert len(idx) >= 5
    crossings = t[idx] + angle[idx] / (angle[idx] - angle[idx + 1]) * (t[idx + 1] - t[idx])
    measured = 2 * np.pi / np.mean(np.diff(crossings))
    # Achieved -6.0e-8 (x) and -1.2e-7 (y) relative: the nonlinear pendulum's
    # amplitude shift (theta0^2 / 16 = 4.8e-8 at 0.05 deg for a simple
    # pendulum, more with the moving trolley). 1e-6 is ~8x the worst; a wrong
    # frequency formula (e.g. sqrt(g/l), without the 1 + m_p/M) is off by >= 3 %.
    assert measured == pytest.approx(omega, rel=1e-6)
    assert omega != pytest.approx(np.sqrt(params.gravity / params.rope_length), rel=1e-2)


def test_energy_is_conserved_over_60_s():
    params = CraneParams()
    s0 = np.zeros(8)
    s0[2], s0[3], s0[4], s0[5] = np.deg2rad(15.0), np.deg2rad(-8.0), 0.4, -0.3
    t, traj, m, d = _free_swing(Plant(crane=params), s0, 60.0)
    e = np.array([total_energy(params, s) for s in traj[::100]])
    scale = abs(e[0])
    # Achieved 3.3e-14 relative drift with RK4 at 1 ms; 1e-12 is 30x. The
    # energy that moves between kinetic and potential is ~5e4 J (3e-2 of the
    # scale), so an error in either term of total_energy shows far above this.
    assert np.abs(e - e[0]).max() / scale < 1e-12
    assert np.ptp([total_energy(params, np.r_[s[:4], 0, 0, 0, 0]) for s in traj[::100]]) > 1e-3 * scale
    # MuJoCo's own energy bookkeeping agrees with ours up to a constant offset
    # (the bridge and trolley's heights, the pivot's height for the payload).
    m.opt.enableflags |= mujoco.mjtEnableBit.mjENBL_ENERGY
    mujoco.mj_forward(m, d)
    st = CraneState(m, d)
    g = params.gravity
    offset = g * (params.bridge_mass * d.xipos[m.body("bridge").id][2] + params.trolley_mass * d.xipos[m.body("trolley").id][2])
    offset += params.payload_mass * g * d.site("pivot").xpos[2]
    # Achieved 3.1e-14 relative (rounding of two sums of ~1e6 J); 1e-12 is 30x.
    assert sum(d.energy) - offset == pytest.approx(total_energy(params, st.generalized()), rel=1e-12)


def test_parameter_change_reaches_compiled_model():
    params = CraneParams(payload_mass=30_000, rope_length=6.0)
    m = build_model(Plant(crane=params))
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
    assert load_spec().body("payload").mass == 16_000


@pytest.mark.parametrize(
    "section, field, value, needle",
    [
        (CraneParams, "payload_mass", 0.0, "crane.payload_mass"),
        (CraneParams, "bridge_mass", -1.0, "crane.bridge_mass"),
        (CraneParams, "trolley_mass", 1e-4, "crane.trolley_mass"),  # below MuJoCo's smallest body mass
        (CraneParams, "rope_length", float("nan"), "crane.rope_length"),
        (CraneParams, "gravity", float("inf"), "crane.gravity"),
        (Sim, "timestep", 0.0, "sim.timestep"),  # the timestep now lives in the sim section
        (Sim, "timestep", 0.5, "sim.timestep"),
    ],
)
def test_invalid_parameters_name_the_field(section, field, value, needle):
    with pytest.raises(UsageError, match=needle.replace(".", r"\.")):
        section(**{field: value})


def test_crane_section_has_no_numerics():
    # Scenario files keep the step in [sim]; [crane] refuses it.
    with pytest.raises(UsageError, match=r"crane\.timestep"):
        resolve(({"crane": {"timestep": 0.001}}, "test"))


def test_linearize_command(tmp_path, capsys):
    from crane_mj.cli import main

    out = tmp_path / "lin.json"
    assert main(["linearize", "--set", "crane.payload_mass=30000", "--set", "crane.rope_length=6", "--json", str(out)]) == 0
    doc = json.loads(out.read_text())
    params = CraneParams(payload_mass=30_000, rope_length=6.0)
    for axis in ("x", "y"):
        A, B = axis_matrices(params, axis)
        np.testing.assert_allclose(doc["analytic"][axis]["A"], A, rtol=0, atol=0)  # JSON round-trips doubles exactly
        np.testing.assert_allclose(doc["mujoco"][axis]["A"], A, rtol=FD_RTOL, atol=FD_ATOL_A)
        np.testing.assert_allclose(doc["mujoco"][axis]["B"], B, rtol=FD_RTOL, atol=0)
        assert doc["max_abs_difference"][axis] < 1e-10  # achieved 1.5e-11 (A[3,2] of y, about 2.3)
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
