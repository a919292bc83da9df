"""The shape every controller shares, and checks of the designs' inputs."""

from __future__ import annotations

import numpy as np

STATE_SIZE = 4  # [position m, velocity m/s, angle rad, angular velocity rad/s]


class Controller:
    """A single-axis controller designed from a linear model (A, B).

    Called once per control tick as
    ``force = controller(t, state, reference, rope_length)`` (see
    :meth:`__call__`). Stateful controllers clear their memory in
    :meth:`reset`.

    Attributes
    ----------
    name : str
        The design's name (``"lqr"``, ``"lqr-smc"``, ...).
    has_sliding_variable : bool
        True for controllers that keep their last sliding variable in
        ``sigma``.
    stateful : bool
        True for controllers whose output depends on earlier calls
        (integrators, filters): a gain schedule must call them every tick.
    sigma : float or None
        The last sliding variable, sigma = S (x - x_ref) in the units the
        design's surface S gives it; None for the others.
    """

    name = "controller"
    #: True for controllers that report a sliding variable in ``sigma``.
    has_sliding_variable = False
    #: True for controllers whose output depends on earlier calls (integrators,
    #: filters): a gain schedule must call them every tick.
    stateful = False
    sigma = None

    def __call__(self, t: float, state, reference: float, rope_length: float | None = None) -> float:  # pragma: no cover - interface
        """The drive force for one control tick.

        Parameters
        ----------
        t : float
            Time, s.
        state : array_like, shape (4,)
            [position m, velocity m/s, angle rad, angular velocity rad/s].
        reference : float
            The position set point, m.
        rope_length : float or None
            The current rope length, m (None where it is not known).

        Returns
        -------
        float
            The drive force, N.
        """
        raise NotImplementedError

    def reset(self) -> None:
        """Forget all internal state (integrators, filters, previous time)."""


def check_single_model(plan_model, double_design: str) -> None:
    """Refuse ``plan_model = "double"`` in a design made on the single pendulum.

    Parameters
    ----------
    plan_model : {None, "single"}
        controller.plan_model as the design was given it.
    double_design : str
        The double pendulum's counterpart, named in the message.
    """
    if plan_model not in (None, "single"):
        raise ValueError(f"plan_model = {plan_model!r}: this design is the single pendulum's; the double "
                         f"pendulum's is {double_design} (crane_mj.sim.design picks it)")


def check_model(A, B) -> tuple[np.ndarray, np.ndarray]:
    """A design's linear model, checked.

    Parameters
    ----------
    A : array_like, shape (4, 4)
        State matrix, 1/s, for [position m, velocity m/s, angle rad, angular
        velocity rad/s].
    B : array_like, shape (4, 1)
        Input matrix for the drive force, N.

    Returns
    -------
    (numpy.ndarray, numpy.ndarray)
        A (4, 4) and B (4, 1) as float arrays.

    Raises
    ------
    ValueError
        For other shapes, non-finite values or an uncontrollable pair.
    """
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float).reshape(-1, 1)
    if A.shape != (STATE_SIZE, STATE_SIZE) or B.shape != (STATE_SIZE, 1):
        raise ValueError(f"expected A 4x4 and B 4x1, got A {A.shape} and B {B.shape}")
    if not (np.isfinite(A).all() and np.isfinite(B).all()):
        raise ValueError("A and B must be finite")
    ctrb = np.hstack([np.linalg.matrix_power(A, k) @ B for k in range(STATE_SIZE)])
    # Scale-free rank test: normalise each column (the crane's B is ~1e-6).
    norms = np.linalg.norm(ctrb, axis=0)
    if np.any(norms == 0) or np.linalg.matrix_rank(ctrb / norms, tol=1e-9) < STATE_SIZE:
        raise ValueError("(A, B) is not controllable: the design needs a controllable pair")
    return A, B


def check_weight(W, name: str, *, positive_definite: bool = False) -> np.ndarray:
    """A design's 4x4 weight, checked.

    Parameters
    ----------
    W : array_like
        4x4 and symmetric, or a length-4 vector meaning its diagonal.
    name : str
        Its name in messages.
    positive_definite : bool
        Require definite rather than semi-definite.

    Returns
    -------
    numpy.ndarray, shape (4, 4)

    Raises
    ------
    ValueError
        For another shape, an asymmetric or indefinite matrix.
    """
    W = np.asarray(W, dtype=float)
    if W.ndim == 1:
        W = np.diag(W)
    if W.shape != (STATE_SIZE, STATE_SIZE):
        raise ValueError(f"{name} must be 4x4 or a length-4 diagonal, got shape {W.shape}")
    if not np.isfinite(W).all() or not np.allclose(W, W.T):
        raise ValueError(f"{name} must be finite and symmetric")
    eig = np.linalg.eigvalsh(W)
    if positive_definite and eig.min() <= 0:
        raise ValueError(f"{name} must be positive definite, smallest eigenvalue {eig.min():g}")
    if eig.min() < -1e-12 * max(1.0, abs(eig).max()):
        raise ValueError(f"{name} must be positive semi-definite, smallest eigenvalue {eig.min():g}")
    return W


def check_positive(value, name: str, *, allow_zero: bool = False) -> float:
    """A design's scalar option, checked.

    Parameters
    ----------
    value : float
        The value (a bool is not a number here).
    name : str
        Its name in messages.
    allow_zero : bool
        Accept 0.

    Returns
    -------
    float

    Raises
    ------
    ValueError
        For a non-number, a non-finite, negative (or zero) value.
    """
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise ValueError(f"{name} must be a number, got {value!r}")
    value = float(value)
    if not np.isfinite(value) or value < 0 or (value == 0 and not allow_zero):
        rule = "non-negative" if allow_zero else "positive"
        raise ValueError(f"{name} must be {rule} and finite, got {value!r}")
    return value


class CraneController:
    """A controller of the whole crane: both drives (and optionally the hoist) at once.

    Called once per control tick (see :meth:`__call__`). A coupled law (an
    MPC, a learned policy) subclasses this, or is any object with this
    ``__call__`` and a ``reset()``; the per-axis designs are wrapped by
    :class:`PerAxis`.

    Attributes
    ----------
    name : str
        Its name in reports.
    commands_hoist : bool
        True for controllers whose output has a third element, the hoist's
        command.
    """

    name = "crane-controller"
    #: True for controllers whose output has a third element, the hoist's command.
    commands_hoist = False

    def __call__(self, t: float, state_x, state_y, rope_length: float, reference_x: float,
                 reference_y: float):  # pragma: no cover - interface
        """The drives' commands for one control tick.

        Parameters
        ----------
        t : float
            Time, s.
        state_x, state_y : array_like, shape (4,)
            Each axis's [position m, velocity m/s, angle rad, angular
            velocity rad/s]: measured, or the observer's estimate where the
            scenario senses the crane.
        rope_length : float
            The rope length, m.
        reference_x, reference_y : float
            The position set points, m.

        Returns
        -------
        tuple of float
            ``(u_x, u_y)``: the force in N for a force drive, the speed set
            point in m/s for a ``drive_*.mode = "speed"`` drive; or
            ``(u_x, u_y, hoist)`` where ``hoist`` replaces the hoist servo's
            planned target (its ctrl, m of slide) for a controller that
            hoists (``commands_hoist``).
        """
        raise NotImplementedError

    def reset(self) -> None:
        """Forget all internal state before a run."""


class PerAxis(CraneController):
    """Per-axis :class:`Controller` objects as one whole-crane controller.

    The closed loop calls built-in designs per axis directly (one call fewer
    per tick); this wrapper is for code that wants one interface for every
    controller (the Gymnasium policy, user code).

    Parameters
    ----------
    controllers : dict
        ``{"x": Controller or None, "y": Controller or None}``; an axis
        without one gets no command (0 N).

    Attributes
    ----------
    axes : dict
        ``{"x": Controller or None, "y": ...}``.
    name : str
        The designs' names joined by "+", "none" for neither.

    Raises
    ------
    ValueError
        For an axis other than x and y.
    """

    def __init__(self, controllers: dict):
        unknown = set(controllers) - {"x", "y"}
        if unknown:
            raise ValueError(f"controllers for unknown axes {sorted(unknown)}; axes are x and y")
        self.axes = {a: controllers.get(a) for a in ("x", "y")}
        self.name = "+".join(sorted({c.name for c in self.axes.values() if c is not None})) or "none"

    def __call__(self, t, state_x, state_y, rope_length, reference_x, reference_y):
        """Each axis's force, N, from its controller (see :meth:`CraneController.__call__`)."""
        cx, cy = self.axes["x"], self.axes["y"]
        return (0.0 if cx is None else cx(t, state_x, reference_x, rope_length),
                0.0 if cy is None else cy(t, state_y, reference_y, rope_length))

    def reset(self) -> None:
        """Reset both axes' controllers."""
        for c in self.axes.values():
            if c is not None:
                c.reset()
