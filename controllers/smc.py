"""LQR-designed sliding-mode control (thesis section 2, steps 1-5) and two
chattering-free variants on the same surface.

The surface sigma = S (x - x_ref) comes from the optimal-sliding-surface
method of Utkin and Young (Edwards and Spurgeon, ch. 4): regular form by a QR
factorisation of B, a reduced Riccati equation, M and S = S2 [M 1] T.
"""

from __future__ import annotations

import math

import numpy as np

from .base import Controller, check_model, check_positive, check_weight
from .riccati import care

#: Thesis surface weight (spec section 2, step 2).
THESIS_QS = (2e3, 1e4, 2e6, 2e6)
#: Default width phi of the boundary layer of :class:`BoundaryLayerSMC`, in
#: units of sigma: the one place it is written (the class and
#: :func:`smc_boundary` default to it; the scenario's ``controller.phi``, unset,
#: leaves it to them).
BOUNDARY_LAYER = 0.01


def regular_form(B: np.ndarray) -> np.ndarray:
    """The thesis's step 1: an orthogonal T with T B = [0, 0, 0, B2]^T.

    T is the transposed complete Q of B's QR factorisation with its rows
    reversed, as the thesis's T (its M follows from this choice of basis); its
    last row is -B^T / |B|.

    Parameters
    ----------
    B : array_like, shape (4, 1)
        The input matrix, per N.

    Returns
    -------
    numpy.ndarray, shape (4, 4)
        T.
    """
    B = np.asarray(B, dtype=float).reshape(-1, 1)
    Qf, _ = np.linalg.qr(B, mode="complete")
    T = Qf.T[::-1].copy()
    target = -B.ravel() / np.linalg.norm(B)
    if T[-1] @ target < 0:  # LAPACK's sign convention is not guaranteed
        T[-1] *= -1
    return T


def sliding_surface(A: np.ndarray, B: np.ndarray, *, Qs=THESIS_QS,
                    S2: float = 1.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The thesis's steps 1-4: the optimal sliding surface of Utkin and Young.

    Parameters
    ----------
    A : array_like, shape (4, 4)
        The axis's state matrix, 1/s, for [position m, velocity m/s, angle
        rad, angular velocity rad/s] (:func:`crane_mj.linearize`).
    B : array_like, shape (4, 1)
        Its input matrix for the drive force, N.
    Qs : array_like
        The surface's state weight, 4x4 or its diagonal, positive definite
        (thesis diag(2e3, 1e4, 2e6, 2e6)).
    S2 : float
        The surface's scale (its last element in the regular form).

    Returns
    -------
    T : numpy.ndarray, shape (4, 4)
        The regular form's basis (:func:`regular_form`).
    M : numpy.ndarray, shape (3,)
        The reduced Riccati solution's gain.
    S : numpy.ndarray, shape (4,)
        The surface, sigma = S (x - x_ref).

    Raises
    ------
    ValueError
        For an uncontrollable pair or a weight whose Q22 block is not positive.
    """
    A, B = check_model(A, B)
    Qs = check_weight(Qs, "Qs", positive_definite=True)
    S2 = check_positive(S2, "S2")
    T = regular_form(B)
    At = T @ A @ T.T
    Qt = T @ Qs @ T.T
    A11, A12 = At[:3, :3], At[:3, 3:]
    Q11, Q12, Q22 = Qt[:3, :3], Qt[:3, 3:], Qt[3:, 3:]
    Q22inv = np.linalg.inv(Q22)
    Qhat = Q11 - Q12 @ Q22inv @ Q12.T
    Ahat = A11 - A12 @ Q22inv @ Q12.T
    # A^T P + P A^ - P A12 Q22^-1 A12^T P + Q^ = 0 (step 3; eq. 2.36 corrected)
    P = care(Ahat, A12, Qhat, Q22)
    M = Q22inv @ (Q12.T + A12.T @ P)
    S = S2 * np.hstack([M, np.ones((1, 1))]) @ T
    return T, M.ravel(), S.ravel()


def sliding_poles(A: np.ndarray, B: np.ndarray, *, Qs=THESIS_QS) -> np.ndarray:
    """The poles of the reduced (sliding) dynamics A11 - A12 M.

    Parameters
    ----------
    A : array_like, shape (4, 4)
        The axis's state matrix, 1/s, for [position m, velocity m/s, angle
        rad, angular velocity rad/s] (:func:`crane_mj.linearize`).
    B : array_like, shape (4, 1)
        Its input matrix for the drive force, N.
    Qs : array_like
        The surface's state weight, 4x4 or its diagonal, positive definite
        (thesis diag(2e3, 1e4, 2e6, 2e6)).

    Returns
    -------
    numpy.ndarray, shape (3,)
        The poles, 1/s.
    """
    T, M, _ = sliding_surface(A, B, Qs=Qs)
    At = T @ np.asarray(A, dtype=float) @ T.T
    return np.linalg.eigvals(At[:3, :3] - At[:3, 3:] @ M.reshape(1, 3))


class _SlidingBase(Controller):
    """Equivalent control -(SB)^-1 S A x plus a reaching term of sigma."""

    has_sliding_variable = True

    def __init__(self, A, B, S):
        A, B = check_model(A, B)
        self.S = np.asarray(S, dtype=float).ravel()
        self.SB = float(self.S @ B.ravel())
        if abs(self.SB) < 1e-300:
            raise ValueError("S B is zero: the surface cannot be reached through this input")
        self._s = tuple(float(v) for v in self.S)
        self._g = tuple(float(v) for v in -(self.S @ A) / self.SB)
        self.sigma = None

    def _sigma_and_equivalent(self, s, r):
        s0, s1, s2, s3 = self._s
        g0, g1, g2, g3 = self._g
        x, v, a, w = s[0], s[1], s[2], s[3]
        sigma = s0 * (x - r) + s1 * v + s2 * a + s3 * w
        self.sigma = sigma
        return sigma, g0 * x + g1 * v + g2 * a + g3 * w

    def reset(self):
        self.sigma = None


class SlidingMode(_SlidingBase):
    """Classic LQR-SMC, thesis eq. 3.15:
    u = -(SB)^-1 S A x - (eta0 + eta1 |SB|) (SB)^-1 sign(sigma).

    eta0 (1/s) sets the reaching speed, d sigma/dt = -eta0 sign(sigma);
    eta1 (N) bounds the matched disturbance the law rejects.

    Parameters
    ----------
    A : array_like, shape (4, 4)
        The design model's state matrix, 1/s.
    B : array_like, shape (4, 1)
        Its input matrix for the force, N.
    S : array_like, shape (4,)
        The sliding surface (:func:`sliding_surface`).
    eta0 : float
        1/s.
    eta1 : float
        N.
    """

    name = "lqr-smc"

    def __init__(self, A, B, S, *, eta0=1.0, eta1=0.0):
        super().__init__(A, B, S)
        self.eta0 = check_positive(eta0, "eta0")
        self.eta1 = check_positive(eta1, "eta1", allow_zero=True)
        self._k = (self.eta0 + self.eta1 * abs(self.SB)) / self.SB
        # Everything the per-tick law needs, in one tuple (one attribute lookup).
        self._law = (*self._s, *self._g, self._k)

    def __call__(self, t, s, r, l=None):
        s0, s1, s2, s3, g0, g1, g2, g3, k = self._law
        x, v, a, w = s
        sigma = s0 * (x - r) + s1 * v + s2 * a + s3 * w
        self.sigma = sigma
        u = g0 * x + g1 * v + g2 * a + g3 * w
        # - k sign(sigma), with sign(0) = 0, by branches (cheaper than bool arithmetic)
        if sigma > 0.0:
            return u - k
        if sigma < 0.0:
            return u + k
        return u


class BoundaryLayerSMC(SlidingMode):
    """Classic SMC with sign(sigma) replaced by sat(sigma / phi).

    Inside the layer |sigma| < phi the reaching term is linear, a first-order
    decay of sigma with time constant phi / eta0; outside it is the classic law.
    Default phi = :data:`BOUNDARY_LAYER` (0.01): ten times the sigma change one 1 ms step of the classic
    law makes (eta0 dt = 1e-3), so the discrete loop no longer chatters, while
    the layer costs a steady sigma of only about phi * |SB w| / eta0 under a
    matched disturbance w.

    Parameters
    ----------
    A : array_like, shape (4, 4)
        The design model's state matrix, 1/s.
    B : array_like, shape (4, 1)
        Its input matrix for the force, N.
    S : array_like, shape (4,)
        The sliding surface (:func:`sliding_surface`).
    eta0 : float
        1/s.
    eta1 : float
        N.
    phi : float
        The layer's half width, in units of sigma.
    """

    name = "smc-boundary"

    def __init__(self, A, B, S, *, eta0=1.0, eta1=0.0, phi=BOUNDARY_LAYER):
        super().__init__(A, B, S, eta0=eta0, eta1=eta1)
        self.phi = check_positive(phi, "phi")
        self._law = (*self._law, 1.0 / self.phi)

    def __call__(self, t, s, r, l=None):
        s0, s1, s2, s3, g0, g1, g2, g3, k, inv_phi = self._law
        x, v, a, w = s
        sigma = s0 * (x - r) + s1 * v + s2 * a + s3 * w
        self.sigma = sigma
        z = sigma * inv_phi
        return g0 * x + g1 * v + g2 * a + g3 * w - k * (1.0 if z > 1.0 else (-1.0 if z < -1.0 else z))


class SuperTwistingSMC(_SlidingBase):
    """Super-twisting SMC on the LQR surface (Levant's second-order sliding mode).

    u = -(SB)^-1 S A x + (SB)^-1 nu,
    nu = -k1 |sigma|^(1/2) sign(sigma) + z,  dz/dt = -k2 sign(sigma).

    The discontinuity sits in dz/dt, so the force is continuous. The sigma loop
    is d sigma/dt = nu + SB w; it converges in finite time when the disturbance
    rate |d(SB w)/dt| <= L, k2 > L and k1 is large enough (k1 = 1.5 sqrt(L),
    k2 = 1.1 L is the usual rule). Defaults k1 = 1.5, k2 = 1.1 (L = 1 1/s^2,
    about 75 times the thesis's sinusoid, SB w' ~ 0.013); with them sigma(0) ~
    0.26 is reached in about half a second, as classic SMC with eta0 = 1 does.

    ``discretization``: at a 1 kHz tick the explicit (forward Euler) law
    chatters numerically, because |sigma|^(1/2) has infinite slope at zero:
    sigma limit-cycles at about (k1 h / 2)^2 and the force by k1^2 h / (2 |SB|)
    every step. The default "implicit" law (Brogliato and Polyakov's implicit
    discretisation) computes the next sigma of the nominal sigma loop
    sigma' = nu by backward Euler, which has a closed form, and applies the nu
    that lands on it; on the design model it rests exactly on sigma = 0 with no
    numerical chattering. "explicit" gives the textbook forward-Euler law.

    ``horizon`` (s, default 0.05): the implicit law lands on its prediction
    after this time instead of after one tick. At one tick its gain near
    sigma = 0 is 1/h = 1000 1/s, which a drive lag of tens of milliseconds (or
    the y plant under the x-axis design, whose S B is six times larger) turns
    into a limit cycle; 50 ms keeps the gain at 20 1/s, still far faster than
    the sliding dynamics (poles near 0.5 rad/s). None means one tick.

    Parameters
    ----------
    A : array_like, shape (4, 4)
        The design model's state matrix, 1/s.
    B : array_like, shape (4, 1)
        Its input matrix for the force, N.
    S : array_like, shape (4,)
        The sliding surface (:func:`sliding_surface`).
    k1 : float
        The |sigma|^(1/2) gain.
    k2 : float
        The integral term's gain.
    discretization : {"implicit", "explicit"}
        The law's discretisation.
    horizon : float or None
        The implicit law's prediction horizon, s (None: one control tick).
    """

    name = "smc-twisting"
    stateful = True

    def __init__(self, A, B, S, *, k1=1.5, k2=1.1, discretization="implicit", horizon=0.05):
        super().__init__(A, B, S)
        self.k1 = check_positive(k1, "k1")
        self.k2 = check_positive(k2, "k2")
        self.horizon = None if horizon is None else check_positive(horizon, "horizon")
        if discretization not in ("implicit", "explicit"):
            raise ValueError(f"discretization must be 'implicit' or 'explicit', got {discretization!r}")
        self.discretization = discretization
        self._inv_sb = 1.0 / self.SB
        self.reset()

    def reset(self):
        super().reset()
        self._z = 0.0
        self._t_prev = None
        self._h = None

    def __call__(self, t, s, r, l=None):
        sigma, ueq = self._sigma_and_equivalent(s, r)
        if self._t_prev is not None:
            self._h = t - self._t_prev
        self._t_prev = t
        h = self._h
        if self.discretization == "explicit" or not h:
            sgn = (sigma > 0) - (sigma < 0)
            nu = -self.k1 * math.sqrt(abs(sigma)) * sgn + self._z
            self._z -= self.k2 * sgn * (h or 0.0)
            return ueq + self._inv_sb * nu
        # Backward Euler of sigma' = -k1 |sigma|^.5 sgn + z, z' = -k2 sgn over
        # the prediction horizon H (the tick h unless set longer):
        # s + H k1 |s|^.5 sgn(s) + H^2 k2 sgn(s) = a, with a = sigma + H z.
        k1, k2, z = self.k1, self.k2, self._z
        tick = h
        h = self.horizon or tick
        a = sigma + h * z
        dead = h * h * k2
        if abs(a) <= dead:
            s_next, sgn = 0.0, a / dead
        else:
            sgn = 1.0 if a > 0 else -1.0
            c = abs(a) - dead
            q = 0.5 * (-h * k1 + math.sqrt(h * h * k1 * k1 + 4.0 * c))
            s_next = sgn * q * q
        self._z = z - tick * k2 * sgn
        nu = (s_next - sigma) / h
        return ueq + self._inv_sb * nu


def lqr_smc(A: np.ndarray, B: np.ndarray, *, Qs=THESIS_QS, eta0: float = 1.0, eta1: float = 0.0) -> SlidingMode:
    """Design the thesis's LQR-designed SMC (surface from Qs, law eq. 3.15).

    Parameters
    ----------
    A : array_like, shape (4, 4)
        The axis's state matrix, 1/s, for [position m, velocity m/s, angle
        rad, angular velocity rad/s] (:func:`crane_mj.linearize`).
    B : array_like, shape (4, 1)
        Its input matrix for the drive force, N.
    Qs : array_like
        The surface's state weight, 4x4 or its diagonal, positive definite
        (thesis diag(2e3, 1e4, 2e6, 2e6)).
    eta0 : float
        The reaching speed, 1/s: d sigma/dt = -eta0 sign(sigma).
    eta1 : float
        The bound on the matched disturbance the law rejects, N.

    Returns
    -------
    SlidingMode

    Raises
    ------
    ValueError
        For an uncontrollable (A, B), a weight that is not positive definite,
        or a gain out of range.
    """
    _, _, S = sliding_surface(A, B, Qs=Qs)
    return SlidingMode(A, B, S, eta0=eta0, eta1=eta1)


def smc_boundary(A: np.ndarray, B: np.ndarray, *, Qs=THESIS_QS, eta0: float = 1.0, eta1: float = 0.0,
                 phi: float = BOUNDARY_LAYER) -> BoundaryLayerSMC:
    """Design boundary-layer SMC on the thesis's LQR surface: sign(sigma) becomes
    sat(sigma / phi).

    Parameters
    ----------
    A : array_like, shape (4, 4)
        The axis's state matrix, 1/s, for [position m, velocity m/s, angle
        rad, angular velocity rad/s] (:func:`crane_mj.linearize`).
    B : array_like, shape (4, 1)
        Its input matrix for the drive force, N.
    Qs : array_like
        The surface's state weight, 4x4 or its diagonal, positive definite
        (thesis diag(2e3, 1e4, 2e6, 2e6)).
    eta0 : float
        The reaching speed, 1/s.
    eta1 : float
        The bound on the matched disturbance the law rejects, N.
    phi : float
        The boundary layer's width, in units of sigma (default
        :data:`BOUNDARY_LAYER`).

    Returns
    -------
    BoundaryLayerSMC

    Raises
    ------
    ValueError
        For an uncontrollable (A, B), a weight that is not positive definite,
        or a gain out of range.
    """
    _, _, S = sliding_surface(A, B, Qs=Qs)
    return BoundaryLayerSMC(A, B, S, eta0=eta0, eta1=eta1, phi=phi)


def smc_twisting(A: np.ndarray, B: np.ndarray, *, Qs=THESIS_QS, k1: float = 1.5, k2: float = 1.1,
                 discretization: str = "implicit", horizon: float | None = 0.05) -> SuperTwistingSMC:
    """Design super-twisting SMC on the thesis's LQR surface.

    Parameters
    ----------
    A : array_like, shape (4, 4)
        The axis's state matrix, 1/s, for [position m, velocity m/s, angle
        rad, angular velocity rad/s] (:func:`crane_mj.linearize`).
    B : array_like, shape (4, 1)
        Its input matrix for the drive force, N.
    Qs : array_like
        The surface's state weight, 4x4 or its diagonal, positive definite
        (thesis diag(2e3, 1e4, 2e6, 2e6)).
    k1 : float
        The |sigma|^(1/2) gain (1.5 sqrt(L) for a disturbance rate L).
    k2 : float
        The integral term's gain (1.1 L).
    discretization : {"implicit", "explicit"}
        The implicit law (no numerical chattering at a 1 kHz tick) or forward
        Euler.
    horizon : float or None
        The implicit law's prediction horizon, s (None: one control tick).

    Returns
    -------
    SuperTwistingSMC

    Raises
    ------
    ValueError
        For an uncontrollable (A, B), a weight that is not positive definite,
        or a gain out of range.
    """
    _, _, S = sliding_surface(A, B, Qs=Qs)
    return SuperTwistingSMC(A, B, S, k1=k1, k2=k2, discretization=discretization, horizon=horizon)
