"""Loop analysis of one axis on its linear model: the controller's linear
part, the loop broken at the plant input, its margins, the closed-loop poles
and the robust range in payload mass and rope length.

The loop (one axis, reference zero, the state measured exactly)::

    u = C(s) x                     the controller's linear part (LinearLaw)
    F = G_lag(s) e^(-s tau) u      the drive: lag and transport delay
    x = (s I - A)^-1 B F           the axis's linear model (thesis eq. 3.6)

broken at the plant input, the loop gain is L(s) = -C(s) (s I - A)^-1 B
G_lag(s) e^(-s tau) (negative feedback: the closed loop's characteristic
equation is 1 + L = 0). The frequency response keeps the delay exact; the
state space (poles, robust range) replaces it by a Pade approximant of
order :data:`PADE_ORDER`. docs/analysis.md defines every number.

No MuJoCo here: the controllers are the design objects of
crane_mj.controllers (their linear part read from their gains), the plant
the analytic model.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .. import controllers as ctl
from ..plant.analytic import axis_matrices

#: Order of the Pade approximant of the transport delay in every state space
#: (closed-loop poles, robust range); the frequency response uses e^(-j w tau).
#: Order 6 matches the delay's phase to 1e-3 rad up to w tau = 6 (a third of
#: a turn past the delay margin of every design here).
PADE_ORDER = 6

#: Frequency grid of the loop gain, rad/s: 1e-4 to 1e4, points per decade.
OMEGA_RANGE = (1e-4, 1e4)
POINTS_PER_DECADE = 4000


class NotLinear(ValueError):
    """The controller has no linear part to analyse; ``str(exc)`` says why."""


@dataclasses.dataclass(frozen=True)
class LinearLaw:
    """A controller's linear part about rest (reference zero):
    xc' = Ac xc + Bc x, u = Cc xc + Dc x, x the axis state [m, m/s, rad,
    rad/s], u the drive force in N. ``what`` says which part of the law it is.

    Attributes
    ----------
    Ac : numpy.ndarray, shape (n, n)
        The controller's state matrix, 1/s.
    Bc : numpy.ndarray, shape (n, 4)
        Its input matrix from the axis state.
    Cc : numpy.ndarray, shape (1, n)
        Its output matrix, N per controller state unit.
    Dc : numpy.ndarray, shape (1, 4)
        The static gain, N per state unit.
    what : str
        Which part of the law it is.
    """

    Ac: np.ndarray
    Bc: np.ndarray
    Cc: np.ndarray
    Dc: np.ndarray
    what: str

    @classmethod
    def static(cls, D, what: str) -> "LinearLaw":
        """A law without controller state, u = D x.

        Parameters
        ----------
        D : array_like, shape (4,)
            N per state unit.
        what : str
            Which part of the law it is.

        Returns
        -------
        LinearLaw
        """
        return cls(np.zeros((0, 0)), np.zeros((0, 4)), np.zeros((1, 0)), np.asarray(D, dtype=float).reshape(1, 4), what)

    def minimal(self) -> "LinearLaw":
        """The same law with its unobservable states removed.

        Several integrators whose sum is all the output sees are one integrator;
        left in, each redundant one would be a closed-loop pole at 0 that no
        signal shows.

        Returns
        -------
        LinearLaw
        """
        n = self.order
        if not n:
            return self
        O = np.vstack([self.Cc @ np.linalg.matrix_power(self.Ac, k) for k in range(n)])
        O = O / np.maximum(np.linalg.norm(O, axis=1, keepdims=True), 1e-300)
        _, sv, Vt = np.linalg.svd(O)
        r = int((sv > 1e-9 * sv[0]).sum()) if sv[0] > 0 else 0
        T = Vt[:r]
        return LinearLaw(T @ self.Ac @ T.T, T @ self.Bc, self.Cc @ T.T, self.Dc, self.what)

    @property
    def order(self) -> int:
        return self.Ac.shape[0]

    def response(self, s: np.ndarray) -> np.ndarray:
        """The law's frequency response C(s).

        Parameters
        ----------
        s : numpy.ndarray of complex
            Points, 1/s.

        Returns
        -------
        numpy.ndarray, shape (len(s), 4), complex
            N per state unit.
        """
        out = np.broadcast_to(self.Dc, (len(s), 4)).astype(complex)
        if self.order:
            n = self.order
            M = s[:, None, None] * np.eye(n) - self.Ac
            out = out + (self.Cc @ np.linalg.solve(M, np.broadcast_to(self.Bc, (len(s), n, 4))))[:, 0, :]
        return out


def linear_law(controller, rope_length: float, period: float) -> LinearLaw:
    """The linear part of a built-in design acting at ``rope_length`` (m),
    called every ``period`` s.

    Raises
    ------
    NotLinear : the law has none (classic SMC's sign, the explicit
        super-twisting law, the MPC, a speed drive's command, a user's factory).
    """
    c = controller
    if isinstance(c, ctl.GainScheduled):
        i, w = c.weights(rope_length)
        lo, hi = (linear_law(k, rope_length, period) for k in (c.controllers[i], c.controllers[i + 1]))
        return _blend(lo, hi, w, f"{lo.what}, scheduled: {1 - w:.3g} x design at {c.lengths[i]:g} m + "
                                  f"{w:.3g} x design at {c.lengths[i + 1]:g} m")
    if isinstance(c, ctl.PlannedTracker):
        inner = linear_law(c.law, rope_length, period)
        return dataclasses.replace(inner, what=f"the feedback on the error from the plan: {inner.what}")
    if isinstance(c, ctl.IntegralLQR):
        return LinearLaw(np.zeros((1, 1)), np.array([[1.0, 0, 0, 0]]), np.array([[-c.ki]]), -c.K.reshape(1, 4),
                         "u = -K x - ki int(x) (the integral LQR)")
    if isinstance(c, ctl.LQR):
        return LinearLaw.static(-c.K, "u = -K x")
    if isinstance(c, ctl.PositionServo):
        return LinearLaw.static([-c._kp, -c._kd, 0.0, 0.0], "u = -M (w^2 x + 2 z w x')")
    if isinstance(c, ctl.BoundaryLayerSMC):
        return LinearLaw.static(np.array(c._g) - c._k / c.phi * c.S,
                                "inside the boundary layer |sigma| < phi: u = u_eq - k sigma / phi")
    if isinstance(c, ctl.SlidingMode):
        raise NotLinear("classic SMC switches on sign(sigma): its gain across sigma = 0 is unbounded, so it has no "
                        "linear part (the poles given are those of the ideal sliding motion)")
    if isinstance(c, ctl.SuperTwistingSMC):
        if c.discretization != "implicit":
            raise NotLinear("the explicit super-twisting law has |sigma|^(1/2), of infinite slope at sigma = 0")
        h = c.horizon or period
        return LinearLaw.static(np.array(c._g) - c.S / (c.SB * h),
                                f"the implicit law inside its dead zone: u = u_eq - sigma / (S B H), H = {h:g} s")
    if isinstance(c, ctl.LQRPID):
        return _pid_law(c)
    if isinstance(c, (ctl.ForceToSpeed, ctl.SpeedServo)):
        raise NotLinear("the command is a speed reference to the drive's own speed loop, which this analysis does "
                        "not model")
    raise NotLinear(f"{getattr(c, 'name', type(c).__name__)} has no linear form here (the MPC re-plans under "
                    "constraints; a user's controller is a black box)")


def _blend(lo: LinearLaw, hi: LinearLaw, w: float, what: str) -> LinearLaw:
    """(1 - w) lo + w hi, the two side by side (their states stacked)."""
    import scipy.linalg

    return LinearLaw(scipy.linalg.block_diag(lo.Ac, hi.Ac), np.vstack([lo.Bc, hi.Bc]),
                     np.hstack([(1 - w) * lo.Cc, w * hi.Cc]), (1 - w) * lo.Dc + w * hi.Dc, what).minimal()


def _pid_law(c) -> LinearLaw:
    """LQR-PID's cascade (controllers/pid.py) with every integrator at full
    weight: at rest the EnI weights of every rule are 1."""
    if c.structure != "cascade":
        raise NotLinear(f"LQR-PID structure {c.structure!r}: only the cascade's linear form is written out")
    K, loops = c.K, c.loops
    names = [f"{kind}{k}" for k, g in enumerate(loops) for kind, on in (("i", g.Ki), ("f", g.Kd)) if on]
    n = len(names)

    def x(j):
        r = np.zeros(4 + n)
        r[j] = 1.0
        return r

    def st(name):
        return x(4 + names.index(name))

    rates = {}
    g0, e0 = loops[0], -x(0)
    d0 = np.zeros(4 + n)
    if g0.Kd:
        rates["f0"] = g0.N * (e0 - st("f0"))
        d0 = g0.Kd * rates["f0"]
    if g0.Ki:
        rates["i0"] = e0
    v_ref = K[0] / K[1] * (g0.Kp * e0 + d0)
    u = K[0] * g0.Ki * st("i0") if g0.Ki else np.zeros(4 + n)
    for k, (e, ref) in enumerate(((v_ref - x(1), v_ref), (-x(2), 0.0), (-x(3), 0.0)), 1):
        g = loops[k]
        term = g.Kp * (e + (g.b - 1.0) * ref)
        if g.Ki:
            rates[f"i{k}"] = e
            term = term + g.Ki * st(f"i{k}")
        if g.Kd:
            rates[f"f{k}"] = g.N * (e + (g.c - 1.0) * ref - st(f"f{k}"))
            term = term + g.Kd * rates[f"f{k}"]
        u = u + K[k] * term
    M = np.array([rates[name] for name in names]).reshape(n, 4 + n)
    return LinearLaw(M[:, 4:], M[:, :4], u[4:].reshape(1, n), u[:4].reshape(1, 4),
                     "the cascade with every integrator at full weight (the EnI weights are 1 at rest)").minimal()


@dataclasses.dataclass(frozen=True)
class Drive:
    """The drive between the command and the force: ``lag`` "none", "first"
    (time constant ``tau_lag`` s) or "second" (``wn`` rad/s, ``zeta``), and a
    transport delay ``delay`` s.

    Attributes
    ----------
    lag : {"none", "first", "second"}
        The lag's order.
    tau_lag : float
        The first-order lag's time constant, s.
    wn : float
        The second-order lag's natural frequency, rad/s.
    zeta : float
        Its damping ratio.
    delay : float
        The transport delay, s.
    """

    lag: str = "none"
    tau_lag: float = 0.1
    wn: float = 10.0
    zeta: float = 0.7
    delay: float = 0.0

    def lag_response(self, s):
        """The lag's frequency response.

        Parameters
        ----------
        s : numpy.ndarray of complex
            Points, 1/s.

        Returns
        -------
        numpy.ndarray of complex
            Dimensionless (1 without a lag).
        """
        if self.lag == "first":
            return 1.0 / (self.tau_lag * s + 1.0)
        if self.lag == "second":
            return self.wn**2 / (s * s + 2 * self.zeta * self.wn * s + self.wn**2)
        return np.ones_like(s)

    def state_space(self, pade_order: int = PADE_ORDER):
        """The lag and a Pade delay in series, SISO.

        Parameters
        ----------
        pade_order : int
            The Pade approximation's order.

        Returns
        -------
        (A, B, C, D)
            numpy arrays (empty for an ideal drive).
        """
        blocks = []
        if self.delay > 0:
            blocks.append(_pade_ss(self.delay, pade_order))
        if self.lag == "first":
            blocks.append((np.array([[-1 / self.tau_lag]]), np.array([[1 / self.tau_lag]]), np.array([[1.0]]), np.zeros((1, 1))))
        elif self.lag == "second":
            w, z = self.wn, self.zeta
            blocks.append((np.array([[0, 1], [-w * w, -2 * z * w]]), np.array([[0], [w * w]]), np.array([[1.0, 0]]), np.zeros((1, 1))))
        out = (np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.ones((1, 1)))
        for b in blocks:
            out = _series(out, b)
        return out


def _pade_ss(delay, order):
    """A state space of the [order/order] Pade approximant of e^(-s delay)."""
    import control
    import scipy.signal

    num, den = control.pade(delay, order)
    A, B, C, D = scipy.signal.tf2ss(num, den)
    return A, B, C, D


def _series(first, second):
    """SISO state spaces in series: ``first`` then ``second``."""
    A1, B1, C1, D1 = first
    A2, B2, C2, D2 = second
    n1, n2 = A1.shape[0], A2.shape[0]
    A = np.zeros((n1 + n2, n1 + n2))
    A[:n1, :n1] = A1
    A[n1:, :n1] = B2 @ C1
    A[n1:, n1:] = A2
    B = np.vstack([B1, B2 @ D1])
    C = np.hstack([D2 @ C1, C2])
    return A, B, C, D2 @ D1


def closed_loop_matrix(A, B, law: LinearLaw, drive: Drive, pade_order: int = PADE_ORDER) -> np.ndarray:
    """The closed loop's state matrix over [x (4), drive states, controller states].

    Parameters
    ----------
    A : array_like, shape (4, 4)
        The axis's plant, 1/s, for [m, m/s, rad, rad/s].
    B : array_like, shape (4, 1)
        Its input matrix for the force, N.
    law : LinearLaw
        The controller's linear part.
    drive : Drive
        The drive between command and force.
    pade_order : int
        The delay's Pade order.

    Returns
    -------
    numpy.ndarray
        Square, 1/s.
    """
    Aa, Ba, Ca, Da = drive.state_space(pade_order)
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float).reshape(4, 1)
    na, nc = Aa.shape[0], law.order
    n = 4 + na + nc
    M = np.zeros((n, n))
    # u = Dc x + Cc xc; F = Ca xa + Da u
    M[:4, :4] = A + B @ Da @ law.Dc
    M[:4, 4:4 + na] = B @ Ca
    M[:4, 4 + na:] = B @ Da @ law.Cc
    M[4:4 + na, :4] = Ba @ law.Dc
    M[4:4 + na, 4:4 + na] = Aa
    M[4:4 + na, 4 + na:] = Ba @ law.Cc
    M[4 + na:, :4] = law.Bc
    M[4 + na:, 4 + na:] = law.Ac
    return M


def is_stable(M) -> bool:
    """Whether every eigenvalue lies in the open left half plane.

    Parameters
    ----------
    M : numpy.ndarray
        A state matrix, 1/s.

    Returns
    -------
    bool
        Real parts below -1e-9 1/s.
    """
    return bool(np.linalg.eigvals(M).real.max() < -1e-9)


def loop_gain(A, B, law: LinearLaw, drive: Drive, omega) -> np.ndarray:
    """L(j omega) = -C(j omega) (j omega I - A)^-1 B G_lag(j omega) e^(-j omega tau), the delay exact.

    Parameters
    ----------
    A : array_like, shape (4, 4)
        The axis's plant, 1/s, for [m, m/s, rad, rad/s].
    B : array_like, shape (4, 1)
        Its input matrix for the force, N.
    law : LinearLaw
        The controller's linear part.
    drive : Drive
        The drive between command and force.
    omega : numpy.ndarray
        Frequencies, rad/s.

    Returns
    -------
    numpy.ndarray of complex
        Dimensionless, one per frequency.
    """
    s = 1j * np.asarray(omega, dtype=float)
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float).reshape(4, 1)
    G = np.linalg.solve(s[:, None, None] * np.eye(4) - A, np.broadcast_to(B, (len(s), 4, 1)).astype(complex))[:, :, 0]
    return -np.einsum("ij,ij->i", law.response(s), G) * drive.lag_response(s) * np.exp(-s * drive.delay)


def omega_grid(lo: float = OMEGA_RANGE[0], hi: float = OMEGA_RANGE[1], per_decade: int = POINTS_PER_DECADE):
    """A logarithmic frequency grid.

    Parameters
    ----------
    lo, hi : float
        rad/s.
    per_decade : int
        Points per decade.

    Returns
    -------
    numpy.ndarray
        rad/s.
    """
    return np.logspace(math.log10(lo), math.log10(hi), int(per_decade * math.log10(hi / lo)) + 1)


def loop_margins(A, B, law: LinearLaw, drive: Drive, omega=None) -> dict:
    """The margins of the loop broken at the plant input (delay exact).

    Returns
    -------
    dict : ``crossovers_rad_s`` (every gain crossover, |L| = 1),
        ``phase_margin_deg`` (at each, 180 deg + arg L wrapped to (-180,
        180]; the one of smallest magnitude, with its sign) at ``crossover_rad_s``;
        ``delay_margin_s`` (the smallest added delay that puts a crossover on
        -1: min over crossovers of ((arg L + 180 deg) mod 360 deg) / w_c) at
        ``delay_margin_rad_s``; ``gain_margin_down`` / ``gain_margin_up``
        (the factors on the loop gain, nearest below and above 1, at which
        L crosses -1: 1 / |L| at the phase crossovers; 0 and inf where none)
        at ``gain_margin_down_rad_s`` / ``gain_margin_up_rad_s``; ``Ms`` = max |1 / (1 + L)|
        at ``Ms_rad_s``; ``disk_margin`` alpha = 1 / max |S - 1/2| (balanced
        disk, skew 0) with its gain and phase ranges. inf where unbounded.
    """
    from scipy.optimize import brentq

    w = omega_grid() if omega is None else np.asarray(omega, dtype=float)
    L = loop_gain(A, B, law, drive, w)

    def at(om):
        return loop_gain(A, B, law, drive, np.array([om]))[0]

    crossovers = _roots(lambda om: math.log(abs(at(om))), w, np.log(np.abs(L)), brentq)
    pm, dm = [], []
    for wc in crossovers:
        phi = (np.angle(at(wc)) + math.pi) % (2 * math.pi)  # lag still to go before -1, in [0, 2 pi)
        pm.append(math.degrees(phi if phi <= math.pi else phi - 2 * math.pi))
        dm.append(phi / wc)
    down, up = (0.0, None), (math.inf, None)
    for wp in _roots(lambda om: _unit_imag(at(om)), w, L.imag / np.abs(L), brentq):
        v = at(wp)
        if abs(v.imag) > 1e-6 * abs(v) or v.real >= 0:
            continue  # through a pole on the axis (|L| infinite), or on the positive real axis
        k = 1.0 / abs(v)
        if k < 1 and k > down[0]:
            down = (k, wp)
        elif k > 1 and k < up[0]:
            up = (k, wp)
    out = {"crossovers_rad_s": crossovers}
    i = int(np.argmin(np.abs(pm))) if pm else None
    j = int(np.argmin(dm)) if dm else None
    out.update(phase_margin_deg=pm[i] if pm else math.inf, crossover_rad_s=crossovers[i] if pm else None,
               delay_margin_s=dm[j] if dm else math.inf, delay_margin_rad_s=crossovers[j] if dm else None,
               gain_margin_down=down[0], gain_margin_down_rad_s=down[1], gain_margin_up=up[0], gain_margin_up_rad_s=up[1])
    ms, w_ms = _peak(lambda v: np.abs(1.0 / (1.0 + v)), L, w, at)
    peak, _ = _peak(lambda v: np.abs(1.0 / (1.0 + v) - 0.5), L, w, at)
    alpha = 1.0 / peak
    out.update(Ms=ms, Ms_rad_s=w_ms, disk_margin=alpha, **_disk(alpha))
    return out


def _unit_imag(v) -> float:
    return float(v.imag / abs(v))


def _roots(f, w, values, brentq) -> list[float]:
    """The roots of f between grid points where ``values`` (f on the grid) changes sign."""
    out = []
    ok = np.isfinite(values)
    for i in np.nonzero(ok[:-1] & ok[1:] & (np.sign(values[:-1]) * np.sign(values[1:]) < 0))[0]:
        out.append(float(brentq(f, w[i], w[i + 1], xtol=1e-13 * w[i], rtol=4 * np.finfo(float).eps)))
    return out


def _peak(g, L, w, at):
    """The largest g(L(j w)) and its w: the grid's best, refined between its neighbours."""
    from scipy.optimize import minimize_scalar

    vals = g(L)
    vals[~np.isfinite(vals)] = 0.0
    i = int(np.argmax(vals))
    lo, hi = w[max(i - 1, 0)], w[min(i + 1, len(w) - 1)]
    r = minimize_scalar(lambda om: -float(g(at(om))), bounds=(lo, hi), method="bounded",
                        options={"xatol": 1e-10 * w[i]})
    if -r.fun > vals[i]:
        return float(-r.fun), float(r.x)
    return float(vals[i]), float(w[i])


def _disk(alpha: float) -> dict:
    """The gain range and phase margin a balanced disk margin alpha guarantees."""
    if alpha >= 2:
        return {"disk_gain_margin": [0.0, math.inf], "disk_phase_margin_deg": 90.0 if alpha == 2 else
                math.degrees(2 * math.atan(alpha / 2))}
    return {"disk_gain_margin": [(1 - alpha / 2) / (1 + alpha / 2), (1 + alpha / 2) / (1 - alpha / 2)],
            "disk_phase_margin_deg": math.degrees(2 * math.atan(alpha / 2))}


def poles(M) -> list[tuple[float, float, float, float]]:
    """The eigenvalues of a state matrix, slowest first.

    Parameters
    ----------
    M : numpy.ndarray
        1/s.

    Returns
    -------
    list of (float, float, float, float)
        (re 1/s, im rad/s, wn rad/s, zeta), zeta = -re / wn (1 for a pole at 0).
    """
    out = []
    for p in sorted(np.linalg.eigvals(M), key=lambda p: (abs(p), p.imag)):
        wn = abs(p)
        out.append((float(p.real), float(p.imag), float(wn), float(-p.real / wn) if wn > 0 else 1.0))
    return out


def stable_range(stable_at, nominal: float, lo: float, hi: float, points: int = 49, rtol: float = 1e-6):
    """The edges of the stable interval around ``nominal`` within [lo, hi].

    Found by walking a geometric grid out from ``nominal`` to the first
    unstable point and bisecting (in log) between it and the last stable one
    to ``rtol``.

    Parameters
    ----------
    stable_at : callable
        value -> bool.
    nominal : float
        Where to start (in the value's unit).
    lo, hi : float
        The search's bounds.
    points : int
        The grid's points each way.
    rtol : float
        The edges' relative tolerance.

    Returns
    -------
    list of float or None
        [a, b]: an edge equal to ``lo`` or ``hi`` means stable to the end of
        the search; None if ``nominal`` itself is unstable.
    """
    if not stable_at(nominal):
        return None
    edges = []
    for end in (lo, hi):
        grid = np.geomspace(nominal, end, points)[1:]
        good, edge = nominal, end
        for v in grid:
            if stable_at(v):
                good = v
                continue
            bad = v
            while abs(math.log(bad / good)) > rtol:
                mid = math.sqrt(bad * good)
                good, bad = (mid, bad) if stable_at(mid) else (good, mid)
            edge = good
            break
        edges.append(float(edge))
    return edges


def crane_range(params, axis: str, law_at, drive: Drive, what: str, search) -> list | None:
    """The stable range of payload mass or rope length of the true linear plant.

    Parameters
    ----------
    params : CraneParams
        The true crane.
    axis : {"x", "y"}
        The axis.
    law_at : callable
        rope length m -> LinearLaw (a schedule redesigns; a fixed law ignores it).
    drive : Drive
        The drive (delay as Pade, :data:`PADE_ORDER`).
    what : {"payload_mass", "rope_length"}
        Which to vary (kg or m).
    search : (float, float)
        Its bounds.

    Returns
    -------
    list of float or None
        As :func:`stable_range`.
    """
    def stable_at(v):
        p = params.replace(**{what: v})
        A, B = axis_matrices(p, axis)
        return is_stable(closed_loop_matrix(A, B, law_at(p.rope_length), drive))

    return stable_range(stable_at, getattr(params, what), *search)
