"""The closed loop: controllers act on the MuJoCo crane only through its motors.

One loop serves every scenario. Per physics step it reads the state, calls
each axis's controller at control ticks (zero-order hold between them),
passes the commands through the step hook if the run has one, writes the
commands plus any matched disturbance to the motors and steps MuJoCo.
After each step it records MuJoCo's sensors, which MuJoCo computes at the
start of the step: the state, the payload site and the force each actuator
applied, all at the sample time. Samples gather in a flat array of doubles
that is moved into numpy, and checked for divergence, once per block.
"""

from __future__ import annotations

import array
import collections
import math
import numbers

import mujoco
import numpy as np

from ..errors import DivergenceError, UsageError
from ..plant import Plant
from ..plant.model import AXIS_ACTUATORS, CraneState, travel_limits
from ..scenario.fields import show
from .inputs import Inputs, per_axis
from .trajectory import Trajectory, derived_columns

# Warnings, diverging states and the sway bound are checked once per this
# many steps (the first bad sample is found exactly whatever the block; a
# block costs ~30 us of numpy calls, 0.03 us a step at 1000). A run with no
# input at all is also checked for energy growth, which is dated at its
# block's end: its blocks stay at FREE_CHECK_EVERY steps.
CHECK_EVERY = 1000
FREE_CHECK_EVERY = 250
#: Growth of the energy of a crane with no input that counts as divergence, as
#: a fraction of m g l plus the initial kinetic energy: 1 %, far above the
#: integrators' own drift (RK4 3e-14 over 60 s; semi-implicit Euler's bounded
#: O(h w) wobble, 1e-3 at 1 ms), far below what an unstable run reaches.
ENERGY_GROWTH = 0.01
#: Columns the loop writes itself, before MuJoCo's sensors in each row.
LOOP_COLUMNS = ("u_cmd_x", "u_cmd_y", "sigma_x", "sigma_y")

# MuJoCo's warnings during a run, caught instead of printed to stderr and
# MUJOCO_LOG.TXT (mujoco.set_mju_user_warning is process-wide: installed for
# the run, MuJoCo's default put back after it), each with the simulation time
# of the data being stepped: the time of the step that went wrong, since
# MuJoCo warns before it resets.
_warnings: collections.deque = collections.deque(maxlen=16)
_stepping: list = [None]


def _on_warning(message: str) -> None:
    d = _stepping[0]
    _warnings.append((message, math.nan if d is None else float(d.time)))


def sensor_columns(model: mujoco.MjModel) -> list[str]:
    """Column names of ``sensordata``: a sensor's name, or name_x/_y/_z for 3-vectors."""
    names = []
    for i in range(model.nsensor):
        s = model.sensor(i)
        dim = int(s.dim[0])
        names += [s.name] if dim == 1 else [f"{s.name}_{c}" for c in "xyz"[:dim]]
    return names


def run_closed_loop(model: mujoco.MjModel, plant: Plant, controllers: dict, inputs: Inputs, *, hook=None,
                    data: mujoco.MjData | None = None, progress=None, observer=None) -> Trajectory:
    """Run the crane in closed loop over ``inputs``.

    Parameters
    ----------
    model : the MjModel compiled for ``plant`` (crane_mj.plant.build_model).
    controllers : {"x": Controller or None, "y": ...}, each called per tick as
        ``u = c(t, (position, velocity, angle, rate), reference, rope_length)``
        with t in s, the state in m, m/s, rad, rad/s and the rope length in m;
        or one whole-crane controller (crane_mj.controllers.base.CraneController,
        any object that is not a dict), called per tick as
        ``c(t, state_x, state_y, rope_length, reference_x, reference_y)`` and
        returning ``(u_x, u_y)``, or ``(u_x, u_y, hoist)`` with
        ``c.commands_hoist`` true (the hoist servo's ctrl, m, in place of its plan).
    inputs : crane_mj.sim.inputs.Inputs (set points, disturbances, plans).
    hook : crane_mj.sim.hooks.StepHook, or None.
    observer : crane_mj.sim.sensing.Observer (built on ``data``), or None for
        the exact state: at each tick it samples the sensors and gives the
        controllers its estimate and the measured rope length.
    progress : called as ``progress(samples_done, samples)`` once per block of
        steps (keep it cheap), or None.

    Raises
    ------
    DivergenceError : MuJoCo warned (it resets an unstable state), a value
        became non-finite, or a sway angle passed ``inputs.max_sway``; with
        the time of the first bad sample and the cause.
    """
    whole = None
    if controllers is not None and not isinstance(controllers, dict):
        whole, controllers = controllers, {}
    unknown = set(controllers or {}) - {"x", "y"}
    if unknown:
        raise ValueError(f"controllers for unknown axes {sorted(unknown)}; axes are x and y")
    dt = float(model.opt.timestep)
    n = inputs.steps
    samples = n + 1
    ratio = inputs.control_ratio
    zeros = np.zeros(samples)
    # Per-sample inputs as arrays; each block of steps reads them as lists
    # (indexing a list is cheap, and a block's lists are all that is kept).
    rx, ry = (per_axis(inputs.reference, a, zeros) for a in ("x", "y"))
    wx, wy = (per_axis(inputs.matched, a, zeros) for a in ("x", "y"))
    every = inputs.record_every
    kept = np.arange(0, samples, every)  # the recorded samples, the last always (np.unique would import numpy.ma: 20 ms)
    if kept[-1] != n:
        kept = np.append(kept, n)

    d = data if data is not None else mujoco.MjData(model)
    mujoco.mj_resetData(model, d)
    model.opt.wind[:] = 0.0  # a model is reused across runs: no wind left from the last one
    crane = CraneState(model, d)
    has_hoist = "hoist" in crane.qpos_index
    crane.set_generalized(inputs.initial)
    mujoco.mj_forward(model, d)
    # The pivot rides on the trolley: its world position less the slides is fixed.
    pivot = tuple(float(v) for v in d.site("pivot").xpos - [inputs.initial[0], inputs.initial[1], 0.0])
    cx, cy = (controllers or {}).get("x"), (controllers or {}).get("y")
    for c in (cx, cy, whole):
        if c is not None:
            c.reset()

    iqx, ivx, iqax, ivax = crane.axis_indices("x")
    iqy, ivy, iqay, ivay = crane.axis_indices("y")
    ih = crane.qpos_index["hoist"] if has_hoist else 0
    iux, iuy = (model.actuator(AXIS_ACTUATORS[a]).id for a in ("x", "y"))
    l0 = plant.crane.rope_length
    extra = list(observer.columns) if observer is not None else []
    names = [*LOOP_COLUMNS, *extra, *sensor_columns(model)]
    width = len(names)
    record = np.empty((len(kept), width))
    limits = _Limits(names, inputs.max_sway, travel_limits(model), sparse=observer.sparse if observer is not None else ())
    if observer is not None:
        observer.reset()
    observe = observer
    orow = observer.row if observer is not None else None

    qpos, qvel = d.qpos, d.qvel
    ctrl = memoryview(d.ctrl)  # MuJoCo's controls, written without numpy's per-item dispatch (half the cost)
    # The sensors as raw bytes: appending them costs a copy, no Python floats.
    sensors = memoryview(d.sensordata).cast("B")
    step = mujoco.mj_step
    nan = math.nan
    # A whole-crane controller takes its own branch at a tick: the per-axis
    # built-ins keep theirs, with no wrapper call between the loop and them.
    fc = None if whole is None else whole.__call__
    held = [0.0]  # the hoist command of a controller that hoists, written every step after the hook
    if whole is not None and getattr(whole, "commands_hoist", False):
        if not has_hoist:
            raise UsageError(f"controller {getattr(whole, 'name', type(whole).__name__)!r} commands the hoist, but the "
                             "plant has none (set hoist.target_length)")
        hook = _HoistOverride(hook, ctrl, model.actuator("drive_hoist").id, held)
    # Bound methods, looked up once: calling them skips the instance's __call__ lookup.
    fx = None if cx is None else cx.__call__
    fy = None if cy is None else cy.__call__
    gx = cx if cx is not None and cx.has_sliding_variable else None
    gy = cy if cy is not None and cy.has_sliding_variable else None
    tick = ratio == 1
    ux = uy = 0.0
    sx = sy = nan
    warnings_before = int(d.warning.number.sum())
    # With no input at all (no controller, disturbance, wind, payload force or
    # hoist plan) the crane's energy cannot grow: if it does, the numerics
    # diverged. MuJoCo's energy is computed for such a run only.
    free = (cx is None and cy is None and whole is None and not inputs.matched and inputs.payload_force is None and inputs.wind is None
            and inputs.hoist_ctrl is None)
    flags = int(model.opt.enableflags)
    if free:
        model.opt.enableflags = flags | int(mujoco.mjtEnableBit.mjENBL_ENERGY)
        mujoco.mj_forward(model, d)
        c = plant.crane
        limits.energy = (float(d.energy.sum()), ENERGY_GROWTH * (c.payload_mass * c.gravity * c.rope_length
                                                                 + abs(float(d.energy[1]))))
    block_steps = FREE_CHECK_EVERY if free else CHECK_EVERY
    _warnings.clear()
    _stepping[0] = d

    # Per step: two list copies of the state at a tick, the controller calls,
    # two ctrl writes, and two appends to a flat C array of doubles (the
    # commands, then MuJoCo's sensors as bytes: no Python objects kept); the
    # last sample (t = duration) is recorded with its control tick but not stepped.
    mujoco.set_mju_user_warning(_on_warning)
    try:
        start = row = 0
        while start < samples:
            stop = min(start + block_steps, samples)
            buf = array.array("d")
            put, append = buf.fromlist, buf.frombytes
            brx, bry, bwx, bwy = (a[start:stop].tolist() for a in (rx, ry, wx, wy))
            for k in range(start, stop):
                j = k - start
                if tick or k % ratio == 0:
                    q = qpos.tolist()
                    v = qvel.tolist()
                    t = k * dt
                    if fc is not None:
                        if observe is None:
                            l = l0 + q[ih] if has_hoist else l0
                            ex, ey = (q[iqx], v[ivx], q[iqax], v[ivax]), (q[iqy], v[ivy], q[iqay], v[ivay])
                        else:
                            ex, ey, l = observe(k, q, v)
                            orow = observe.row
                        try:
                            u = fc(t, ex, ey, l, brx[j], bry[j])
                        except (Exception, SystemExit) as exc:  # noqa: BLE001 - a user's controller: one line, where
                            raise UsageError(_failed(whole, t, exc)) from None  # (Ctrl-C stays an interrupt)
                        ux, uy, held[0] = _commands(whole, u, held[0], t)
                    elif observe is None:
                        l = l0 + q[ih] if has_hoist else l0
                        if fx is not None:
                            ux = fx(t, (q[iqx], v[ivx], q[iqax], v[ivax]), brx[j], l)
                        if fy is not None:
                            uy = fy(t, (q[iqy], v[ivy], q[iqay], v[ivay]), bry[j], l)
                    else:  # the controllers act on the observer's estimate and measured rope length
                        ex, ey, l = observe(k, q, v)
                        orow = observe.row
                        if fx is not None:
                            ux = fx(t, ex, brx[j], l)
                        if fy is not None:
                            uy = fy(t, ey, bry[j], l)
                    if gx is not None:
                        sx = gx.sigma
                    if gy is not None:
                        sy = gy.sigma
                if hook is None:
                    cmd_x, cmd_y = ux + bwx[j], uy + bwy[j]
                else:  # the hook's drive dynamics see the disturbance too: it is in the drive's input
                    cmd_x, cmd_y = hook(k, ux, uy, bwx[j], bwy[j])
                try:  # (free in CPython 3.11 unless it raises)
                    ctrl[iux] = cmd_x
                    ctrl[iuy] = cmd_y
                except TypeError:  # the memoryview takes numbers only
                    _not_numbers(k * dt, ux, uy, cx, cy)
                    raise
                if orow is None:
                    put([ux, uy, sx, sy])
                else:  # a sensor sample is recorded at its tick's step only
                    put([ux, uy, sx, sy, *orow])
                    orow = observe.held
                if k == n:
                    mujoco.mj_forward(model, d)  # the sensors of the last sample, not stepped
                    append(sensors)
                    break
                step(model, d)
                append(sensors)
            # Every sample of the block is checked; the kept ones recorded.
            block = np.frombuffer(buf, float).reshape(-1, width)
            _check(d, block, np.arange(start, start + len(block)), start, dt, warnings_before, limits)
            rows = kept[row:row + len(block)]
            rows = rows[rows < start + len(block)] - start
            record[row:row + len(rows)] = block[rows]
            row += len(rows)
            if progress is not None:
                progress(stop, samples)
            start = stop
    finally:
        _stepping[0] = None
        mujoco.set_mju_user_warning(None)  # MuJoCo's own handler again
        model.opt.enableflags = flags

    columns = {name: record[:, j] for j, name in enumerate(names)}  # views of the one record
    for axis, r, w in (("x", rx, wx), ("y", ry, wy)):
        columns[f"ref_{axis}"], columns[f"w_{axis}"] = r[kept], w[kept]
    return Trajectory(t=inputs.t[kept], columns=derived_columns(columns, plant, pivot), plant=plant, pivot=pivot)


def _is_real(v) -> bool:
    """A real number a command may be: Python's or numpy's (a 0-d array
    too), not a bool, a string or an array of numbers."""
    if isinstance(v, (float, int, np.floating, np.integer)):
        return not isinstance(v, bool)
    return isinstance(v, np.ndarray) and v.shape == () and v.dtype.kind in "fiu"


def _commands(whole, u, hoist, t: float = math.nan):
    """(u_x, u_y, hoist) of a whole-crane controller's output at ``t`` (s)
    (``hoist`` kept where it commands none); UsageError naming the
    controller unless it gave two numbers, or three where it commands the
    hoist."""
    try:
        n = len(u)
        if n == 2 and _is_real(u[0]) and _is_real(u[1]):
            return float(u[0]), float(u[1]), hoist
        if n == 3 and _is_real(u[0]) and _is_real(u[1]) and _is_real(u[2]) and getattr(whole, "commands_hoist", False):
            return float(u[0]), float(u[1]), float(u[2])
    except (TypeError, ValueError, IndexError, KeyError):
        pass
    raise UsageError(_bad_commands(whole, u, t))


def _bad_commands(whole, u, t: float) -> str:
    """The one-line message for a whole-crane controller's output that is
    not its commands: what it returned and what is allowed."""
    name = getattr(whole, "name", type(whole).__name__)
    hoists = getattr(whole, "commands_hoist", False)
    allowed = ("(u_x, u_y) or (u_x, u_y, hoist), numbers (N; m/s on a speed drive; the hoist's ctrl)" if hoists
               else "(u_x, u_y), two numbers (N; m/s on a speed drive)")
    when = f" at t = {t:.3f} s" if math.isfinite(t) else ""
    shape = getattr(u, "shape", None)
    if isinstance(shape, tuple) and len(shape) != 1:
        got = f"an array of shape {shape}"
    elif isinstance(u, (str, bytes)):
        got = f"the {type(u).__name__} {show(u)}"
    else:
        try:
            items = list(u)
        except TypeError:
            items = None
        if items is None:
            got = show(u)
        elif len(items) == 3 and not hoists and all(map(_is_real, items)):
            return (f"controller {name!r}{when} returned three values, but it does not command the hoist: return "
                    "(u_x, u_y), or set commands_hoist = True to command the hoist's ctrl with the third")
        elif len(items) in (2, 3) and not all(map(_is_real, items)):
            bad = next(v for v in items if not _is_real(v))
            got = f"{show(u)}, where {show(bad, 30)} ({type(bad).__name__}) is not a number"
        else:
            got = f"{len(items)} values, {show(u)}"
    return f"controller {name!r}{when} returned {' '.join(got.split())}; a whole-crane controller returns {allowed}"


def _not_numbers(t: float, ux, uy, cx, cy) -> None:
    """Raise a one-line UsageError naming the per-axis controller whose
    command is not a number, when, and what it was (nothing if both are)."""
    for axis, u, c in (("x", ux, cx), ("y", uy, cy)):
        if not isinstance(u, numbers.Real):
            name = getattr(c, "name", type(c).__name__)
            raise UsageError(f"controller {name!r} on axis {axis} returned {show(u)} at t = {t:.3f} s; "
                             "a per-axis controller returns the force, one number (N)") from None


def _failed(whole, t: float, exc: BaseException) -> str:
    """One line: the controller that raised, when, what, and the line of
    its code that raised (a ``sys.exit`` named as such: a controller does not
    end the program)."""
    import traceback

    frames = traceback.extract_tb(exc.__traceback__)
    where = f" ({frames[-1].filename}:{frames[-1].lineno})" if frames else ""
    name = getattr(whole, "name", type(whole).__name__)
    if isinstance(exc, SystemExit):
        return (f"controller {name!r} called sys.exit({show(exc.code, 30)}) at t = {t:.3f} s{where}; a controller "
                "returns its commands and cannot end the run (raise an exception to stop it)")
    text = " ".join(str(exc).split())
    return f"controller {name!r} failed at t = {t:.3f} s: {type(exc).__name__}: {text}{where}"


class _HoistOverride:
    """The step hook of a run whose controller commands the hoist: the run's
    own hook (or the plain write of the drive commands), then the hoist's
    ctrl from the controller, over the plan the hook wrote."""

    def __init__(self, hook, ctrl, ihoist: int, held: list):
        self.hook, self.ctrl, self.ihoist, self.held = hook, ctrl, ihoist, held

    def __call__(self, k, ux, uy, wx, wy):
        out = (ux + wx, uy + wy) if self.hook is None else self.hook(k, ux, uy, wx, wy)
        self.ctrl[self.ihoist] = self.held[0]
        return out


class _Limits:
    """Where, in a record row, the values the divergence check bounds sit."""

    def __init__(self, names, max_sway, travel, sparse=()):
        self.sway = [names.index("theta_x"), names.index("theta_y")]
        # Every column must stay finite but the sliding variables (NaN for
        # controllers without one) and the sparse ones (a sensor's samples).
        self.checked = np.array([i not in (2, 3) and n not in sparse for i, n in enumerate(names)])
        self.max_sway = max_sway
        self.travel = [(axis, names.index(axis), *travel[axis]) for axis in ("x", "y")]
        self.energy = None  # (initial J, allowed growth J) of a run with no input
        # The sliding variables (NaN for controllers without one) sit at 2:4.
        assert tuple(names[:4]) == LOOP_COLUMNS

    def fine(self, block) -> bool:
        """Whether every checked value of ``block`` is finite, both sways
        within the bound and both slides within their rails: from the
        columns' extremes alone (a NaN is carried through max and min)."""
        hi, lo = block.max(axis=0), block.min(axis=0)
        ends = np.concatenate((hi[self.checked], lo[self.checked]))
        if not np.isfinite(ends).all():
            return False
        if max(-lo[self.sway].min(), hi[self.sway].max()) > self.max_sway:
            return False
        return all(low <= lo[col] and hi[col] <= high for _, col, low, high in self.travel)

    def bad_rows(self, block) -> np.ndarray:
        """Rows of ``block`` with a non-finite command or sensor value."""
        return np.nonzero(~np.isfinite(block[:, self.checked]).all(axis=1))[0]


_WARNING_NAMES = {int(v): k for k, v in mujoco.mjtWarning.__members__.items() if k != "mjNWARNING"}


def _check(d, block, samples, start, dt, warnings_before, limits) -> None:
    """Raise DivergenceError for a block of recorded rows (``samples``: their
    sample numbers; the block's steps began at ``start``), naming the first
    bad sample's time and the cause."""
    if limits.fine(block) and int(d.warning.number.sum()) == warnings_before and limits.energy is None:
        return  # the common case: two reductions and a comparison, no search
    candidates = []
    if int(d.warning.number.sum()) != warnings_before:
        # MuJoCo warns (and may reset the state, or zero a bad control) and
        # goes on; each warning came with the time of the step it was in.
        kinds = [_WARNING_NAMES.get(i, str(i)) for i, c in enumerate(d.warning.number.tolist()) if c]
        message, when = _warnings[0] if _warnings else ("no message", start * dt)
        k = int(round(when / dt)) if math.isfinite(when) else start
        candidates.append((k, f"MuJoCo warned ({', '.join(kinds)}): {message.split(' Time =')[0].strip()}"))
    bad = limits.bad_rows(block)
    if len(bad):
        candidates.append((int(samples[bad[0]]), "a controller or the state produced a non-finite value"))
    sway = np.abs(block[:, limits.sway])
    over = np.nonzero((sway > limits.max_sway).any(axis=1))[0] if sway.max(initial=0.0) > limits.max_sway else ()
    if len(over):
        i = int(over[0])
        axis = "x" if sway[i, 0] > limits.max_sway else "y"
        candidates.append((int(samples[i]), f"the sway angle theta_{axis} reached {math.degrees(sway[i].max()):.1f} deg, "
                                      f"beyond sim.max_sway_deg = {math.degrees(limits.max_sway):g}"))
    if limits.energy is not None:
        e0, allowed = limits.energy
        grown = float(d.energy.sum()) - e0
        if grown > allowed:
            # MuJoCo's energy is of the last step; date it at the block's end.
            candidates.append((int(samples[-1]), f"the energy grew by {grown:.3g} J with no input "
                                                 f"(more than {allowed:.3g} J): the integration is unstable"))
    for axis, col, low, high in limits.travel:
        pos = block[:, col]
        if pos.min(initial=low) < low or pos.max(initial=high) > high:
            i = int(np.nonzero((pos < low) | (pos > high))[0][0])
            where = "the bridge left its runway" if axis == "x" else "the trolley left its girders"
            candidates.append((int(samples[i]), f"{where}: {axis} = {pos[i]:.6g} m, beyond [{low:g}, {high:g}] m"))
    if not candidates:
        return
    k, why = min(candidates)
    raise DivergenceError(f"at t = {k * dt:.3f} s: {why}", time=k * dt)
