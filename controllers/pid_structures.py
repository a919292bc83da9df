"""The LQR-PID structures the thesis's text allows, written loop by loop.

The thesis's block diagrams are lost (see controllers/pid.py); these are the
readings scripts/pid_search.py ranks against all its LQR-PID figures
(docs/pid_search.md). Every structure takes the four PIDs of Table 3.2, one
per state, each C(s) = Kp (b r - y) + Ki/s (r - y) + Kd N s/(s + N) (c r - y)
(eq. 2.11-2.12), and the LQR gains K (u = K e, e = x_ref - x):

cascade
    the position loop asks for a velocity, the velocity loop for a force,
    the position integral acts beside the cascade through K_0 (today's
    ``lqr-pid``, controllers/pid.py):
    v_ref = (K_0/K_1)(P_0 + D_0), u = K_0 I_0 + K_1 PID_1(v_ref - x_dot)
    + K_2 PID_2(-theta) + K_3 PID_3(-theta_dot).
cascade-inner
    the same with the position integral inside the cascade:
    v_ref = (K_0/K_1) PID_0(e_0) (the velocity loop integrates it again).
parallel
    one PID in front of each LQR gain: u = sum_i K_i PID_i(e_i). The same as
    a PID on each LQR term's output (u = sum_i PID_i(K_i e_i): the PIDs are
    linear and the EnI weights are measured in force either way).
parallel-rate
    as ``parallel``, with the velocity loop's reference the set point's rate
    r_dot (x_ref = [r, r_dot, 0, 0]) in its integral: int(r_dot - x_dot) dt
    = (r - r_0) - (x - x_0) over the move, added as the set point moves (a
    step's rate is an impulse: its P and D parts see -x_dot). The velocity
    integral is then a second position stiffness, K_1 Ki_1 = 1.25e5 N/m
    beside K_0 Kp_0 = 8.5e4 N/m, instead of a spring back to the start.
beside
    the PIDs added to the LQR law, Table 3.2's gains in N per state unit:
    u = K e + sum_i PID_i(e_i).
output
    one PID, the position loop's gains, on the LQR's whole output:
    u = PID_0(K e) (the other three loops' gains do not enter).

With unit loops (Kp = 1, Ki = Kd = 0; zero loops for ``beside``) each is the
LQR (tests/test_pid_structures.py).

The adaptive integrator (EnI; Table 3.2: 20 %, 50 %, 100 %, 100 %) as four
rules, each with the band of the move under way (:class:`MoveBand`:
|K_0| times the move's size, in N):

force
    w_i = max(0, 1 - |K_i e_i| / (EnI_i band)): loop i integrates less the
    more force its own error asks for (today's).
position
    w_i = max(0, 1 - |K_0 e_0| / (EnI_i band)): every loop gated on the
    position error, i.e. on |e_0| against EnI_i of the step.
latch
    w_i as ``force`` until the error first enters its band, then 1 for the
    rest of the move: the adaptation only keeps the step's transient from
    winding the integrators up.
off
    w = 1: plain integrators.

An EnI of 100 % or more switches the adaptation off for that loop in every rule.
"""

from __future__ import annotations

STRUCTURES = ("cascade", "cascade-inner", "parallel", "parallel-rate", "beside", "output")
ENI_RULES = ("force", "position", "latch", "off")


class MoveBand:
    """The EnI band of the move under way, N: |K0| times the move's size.

    A move starts at the first call, and wherever the set point changes after
    holding still for a tick; its size is the largest |r - x_start| seen
    while the set point keeps changing (a step: at once; a smooth or
    trapezoid profile: growing to the whole travel), x_start the position
    where it began. A zero size counts as 1 m (a regulation from rest).

    Parameters
    ----------
    K0 : float
        The LQR's position gain, N/m.
    """

    def __init__(self, K0):
        self.k = abs(K0)
        self.r = self.x0 = None
        self.size, self.held, self.count = 0.0, False, 0  # count: moves begun (a latch resets with each)
        self.band = None

    def __call__(self, r, x) -> float:
        """The band at this tick, for set point ``r`` at position ``x``."""
        if self.r is None or (r != self.r and self.held):
            self.x0, self.size = x, abs(r - x)
            self.count += 1
            self.band = self.k * (self.size or 1.0)
        elif r != self.r:
            self.size = max(self.size, abs(r - self.x0))
            self.band = self.k * (self.size or 1.0)
        self.held = r == self.r
        self.r = r
        return self.band


class _Loop:
    """One PID with its integral, derivative filter and EnI latch."""

    def __init__(self, gains, rule):
        self.g, self.rule = gains, rule
        self.integral = 0.0
        self.filter = None
        self.latched = -1  # the move whose latch closed (see ENI_RULES "latch")

    def weight(self, own, position, band, move) -> float:
        """The EnI weight: ``own`` the force the loop's error asks for,
        ``position`` that of the position error (N), ``band`` N."""
        eni = self.g.EnI
        if self.rule == "off" or eni >= 1.0:
            return 1.0
        if self.rule == "position":
            return 1.0 - abs(position) / (eni * band)
        if self.rule == "latch" and self.latched == move:
            return 1.0
        w = 1.0 - abs(own) / (eni * band)
        if self.rule == "latch" and w > 0.0:
            self.latched = move
            return 1.0
        return w

    def __call__(self, e, ref, dt, first, w, *, integrate=True) -> float:
        """Kp e_P + Ki int(w e dt) + Kd N s/(s + N) e_D, e = ref - y (the
        integral left out with ``integrate=False``, for the cascade)."""
        g = self.g
        if g.Ki and w > 0.0:
            self.integral += w * e * dt
        d = 0.0
        if g.Kd:
            ed = e + (g.c - 1.0) * ref
            f = ed if first else self.filter
            self.filter = (f + g.N * dt * ed) / (1.0 + g.N * dt)  # backward Euler, started at rest
            d = g.Kd * g.N * (ed - self.filter)
        p = g.Kp * (e + (g.b - 1.0) * ref)
        return p + d + (g.Ki * self.integral if integrate else 0.0)


def structured_law(K, loops, structure: str, eni: str):
    """The per-tick law of one LQR-PID structure and EnI rule, with its state.

    Parameters
    ----------
    K : array_like, shape (4,)
        The LQR gain, N per state unit.
    loops : sequence of PIDGains
        The four loops.
    structure : str
        One of :data:`STRUCTURES`.
    eni : str
        One of :data:`ENI_RULES`.

    Returns
    -------
    callable
        ``u = law(t, s, r, l=None)``: the force in N for time s, state [m,
        m/s, rad, rad/s] and set point m.

    Raises
    ------
    ValueError
        For an unknown structure or rule.
    """
    if structure not in STRUCTURES:
        raise ValueError(f"unknown LQR-PID structure {structure!r}; allowed: {', '.join(STRUCTURES)}")
    if eni not in ENI_RULES:
        raise ValueError(f"unknown EnI rule {eni!r}; allowed: {', '.join(ENI_RULES)}")
    K0, K1, K2, K3 = K
    L = [_Loop(g, eni) for g in loops]
    moves = MoveBand(K0)
    last = [None]
    last_r = [None]

    def law(t, s, r, l=None):
        first = last[0] is None
        dt = 0.0 if first else t - last[0]
        last[0] = t
        band = moves(r, s[0])
        mv = moves.count
        e = (r - s[0], -s[1], -s[2], -s[3])
        refs = (r, 0.0, 0.0, 0.0)
        f0 = K0 * e[0]
        if structure in ("cascade", "cascade-inner"):
            w0 = L[0].weight(f0, f0, band, mv)
            inner = structure == "cascade-inner"
            v_ref = K0 / K1 * L[0](e[0], r, dt, first, w0, integrate=inner)
            e1 = v_ref - s[1]
            u = 0.0 if inner else K0 * L[0].g.Ki * L[0].integral
            u += K1 * L[1](e1, v_ref, dt, first, L[1].weight(K1 * e1, f0, band, mv))
            return u + sum(K[i] * L[i](e[i], 0.0, dt, first, L[i].weight(K[i] * e[i], f0, band, mv)) for i in (2, 3))
        if structure == "output":
            lqr = sum(k * x for k, x in zip(K, e))
            return L[0](lqr, K0 * r, dt, first, L[0].weight(lqr, f0, band, mv))
        terms = [L[i](e[i], refs[i], dt, first, L[i].weight(K[i] * e[i], f0, band, mv)) for i in range(4)]
        if structure == "parallel-rate":
            # The set point's move in this tick, integrated exactly (its rate times dt); at the
            # first tick the move from where the crane rests (its earlier set point).
            moved = r - s[0] if first else r - last_r[0]
            if moved and L[1].g.Ki:
                L[1].integral += L[1].weight(0.0, f0, band, mv) * moved
                terms[1] = L[1](e[1], 0.0, 0.0, False, 0.0)
            last_r[0] = r
        if structure in ("parallel", "parallel-rate"):
            return sum(k * p for k, p in zip(K, terms))
        return sum(k * x for k, x in zip(K, e)) + sum(terms)  # beside

    return law
