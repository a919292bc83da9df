"""Compile the crane's MJCF for a parameter set and read its state by name."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import mujoco
import numpy as np

from .params import CraneParams, check_axis

ASSET_DIR = Path(__file__).resolve().parent.parent / "assets"
SCENE_XML = ASSET_DIR / "scene.xml"

#: Joint names per axis: (slide, sway hinge).
AXIS_JOINTS = {"x": ("bridge_x", "sway_x"), "y": ("trolley_y", "sway_y")}
#: Motor actuator per axis.
AXIS_ACTUATORS = {"x": "drive_x", "y": "drive_y"}

# Vertical layout of the hanging visuals relative to the payload's centre of
# mass (a 20 ft container, 2.59 m tall, with a spreader on top).
_CONTAINER_HALF_HEIGHT = 1.295
_SPREADER_GAP = 1.4
_FOLLOW_HEIGHT = 4.0

_INTEGRATORS = {
    "RK4": mujoco.mjtIntegrator.mjINT_RK4,
    "Euler": mujoco.mjtIntegrator.mjINT_EULER,
    "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
    "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
}


def load_spec(path: Path | str = SCENE_XML) -> mujoco.MjSpec:
    """The crane scene as an editable MjSpec (the one asset file, unchanged)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"crane model not found at {path}; install crane-mj from its repository (pip install -e .)")
    return mujoco.MjSpec.from_file(str(path))


def apply_params(spec: mujoco.MjSpec, params: CraneParams) -> mujoco.MjSpec:
    """Write ``params`` into ``spec`` (masses, rope geometry, gravity, step)."""
    spec.body("bridge").mass = params.bridge_mass
    spec.body("trolley").mass = params.trolley_mass
    payload = spec.body("payload")
    payload.mass = params.payload_mass
    length = params.rope_length
    payload.ipos = [0.0, 0.0, -length]
    spec.site("payload").pos = [0.0, 0.0, -length]
    spec.geom("container").pos = [0.0, 0.0, -length]
    spec.geom("spreader").pos = [0.0, 0.0, -length + _SPREADER_GAP]
    rope_end = -max(length - _SPREADER_GAP, 0.05)
    spec.geom("rope").fromto = [0.0, 0.0, 0.0, 0.0, 0.0, rope_end]
    # The follow camera sits 22 m off and 4 m above the payload, whatever the rope.
    spec.camera("follow").pos = [-22.0, -22.0, -length + _FOLLOW_HEIGHT]
    spec.option.timestep = params.timestep
    spec.option.integrator = _INTEGRATORS[params.integrator]
    spec.option.gravity = [0.0, 0.0, -params.gravity]
    return spec


@dataclasses.dataclass(frozen=True)
class PlantOptions:
    """What a real crane adds to the thesis's ideal one (all off by default).

    force_limits: {axis: N} written to the motors' ctrlrange and forcerange.
    viscous: {axis: N s/m} slide damping; coulomb: {axis: N} slide frictionloss.
    hoist: add a slide joint along the rope (``hoist``, positive = longer
    rope) with its motor ``drive_hoist``; the payload moves to a child body.
    """

    force_limits: dict = dataclasses.field(default_factory=dict)
    viscous: dict = dataclasses.field(default_factory=dict)
    coulomb: dict = dataclasses.field(default_factory=dict)
    hoist: bool = False


def _apply_plant(spec: mujoco.MjSpec, plant: PlantOptions, params: CraneParams) -> None:
    for axis, force in plant.force_limits.items():
        act = spec.actuator(AXIS_ACTUATORS[axis])
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.ctrlrange = [-force, force]
        act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.forcerange = [-force, force]
    for axis, c in plant.viscous.items():
        spec.joint(AXIS_JOINTS[axis][0]).damping = [c, 0.0, 0.0]  # MuJoCo 4: linear term first
    for axis, f in plant.coulomb.items():
        spec.joint(AXIS_JOINTS[axis][0]).frictionloss = f
    if plant.hoist:
        _add_hoist(spec, params)


def _add_hoist(spec: mujoco.MjSpec, params: CraneParams) -> None:
    """Move the point mass and its visuals onto a body that slides along the rope."""
    length = params.rope_length
    rope_body = spec.body("payload")
    load = rope_body.add_body(name="load", pos=[0.0, 0.0, -length])
    load.add_joint(name="hoist", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0.0, 0.0, -1.0])
    load.mass = params.payload_mass
    load.ipos = [0.0, 0.0, 0.0]
    load.inertia = [1e-6, 1e-6, 1e-6]
    load.explicitinertial = True
    # The rope body keeps a negligible mass (MuJoCo needs one on a moving body).
    rope_body.mass = 1e-6
    rope_body.ipos = [0.0, 0.0, 0.0]
    rope_body.inertia = [1e-9, 1e-9, 1e-9]
    for name in ("container", "spreader", "rope"):
        g = spec.geom(name)
        kind, size, rgba, pos = g.type, list(g.size), list(g.rgba), list(g.pos)
        spec.delete(g)
        if name != "rope":
            load.add_geom(name=name, type=kind, size=size, rgba=rgba, pos=[pos[0], pos[1], pos[2] + length],
                          contype=0, conaffinity=0, density=0, group=1)
    spec.delete(spec.site("payload"))
    load.add_site(name="payload", pos=[0.0, 0.0, 0.0], size=[0.2, 0.2, 0.2], rgba=[0, 1, 0, 1])
    load.add_site(name="hook", pos=[0.0, 0.0, _SPREADER_GAP], size=[0.05, 0.05, 0.05])
    # The rope is drawn as a tendon from the pivot to the hook; it has no
    # stiffness, limit or actuator, so it changes no dynamics.
    rope = spec.add_tendon(name="rope", width=0.04, rgba=[0.1, 0.1, 0.1, 1])
    rope.wrap_site("pivot")
    rope.wrap_site("hook")
    spec.add_actuator(name="drive_hoist", target="hoist", trntype=mujoco.mjtTrn.mjTRN_JOINT, gear=[1, 0, 0, 0, 0, 0])


def build_model(params: CraneParams | None = None, *, plant: PlantOptions | None = None,
                spec: mujoco.MjSpec | None = None) -> mujoco.MjModel:
    """Compile the crane for ``params`` (Table 3.1 defaults when None) and,
    optionally, the real-crane additions of ``plant``."""
    params = params or CraneParams()
    spec = apply_params(spec or load_spec(), params)
    if plant is not None:
        _apply_plant(spec, plant, params)
    return spec.compile()


class CraneState:
    """Named access to the crane's state in an (MjModel, MjData) pair.

    Positions in m, angles in rad, forces in N. Every index is looked up by
    element name once, at construction.
    """

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData):
        self.model = model
        self.data = data
        self.qpos_index = {}
        self.dof_index = {}
        for axis, joints in AXIS_JOINTS.items():
            for joint in joints:
                j = model.joint(joint)
                self.qpos_index[joint] = int(j.qposadr[0])
                self.dof_index[joint] = int(j.dofadr[0])
        self.actuator_index = {axis: model.actuator(name).id for axis, name in AXIS_ACTUATORS.items()}
        self.payload_site = model.site("payload").id
        self.pivot_site = model.site("pivot").id

    def axis_qpos_indices(self, axis: str) -> tuple[int, int]:
        """qpos indices (slide, sway hinge) of ``axis``."""
        check_axis(axis)
        slide, sway = AXIS_JOINTS[axis]
        return self.qpos_index[slide], self.qpos_index[sway]

    def axis_dof_indices(self, axis: str) -> tuple[int, int]:
        """dof (qvel) indices (slide, sway hinge) of ``axis``."""
        check_axis(axis)
        slide, sway = AXIS_JOINTS[axis]
        return self.dof_index[slide], self.dof_index[sway]

    def axis_state(self, axis: str) -> np.ndarray:
        """[position m, velocity m/s, sway angle rad, sway rate rad/s] of ``axis``."""
        qp, qa = self.axis_qpos_indices(axis)
        vp, va = self.axis_dof_indices(axis)
        d = self.data
        return np.array([d.qpos[qp], d.qvel[vp], d.qpos[qa], d.qvel[va]])

    def set_axis_state(self, axis: str, state) -> None:
        """Set [position, velocity, angle, rate] of ``axis`` (call mj_forward after)."""
        qp, qa = self.axis_qpos_indices(axis)
        vp, va = self.axis_dof_indices(axis)
        d = self.data
        d.qpos[qp], d.qvel[vp], d.qpos[qa], d.qvel[va] = (float(v) for v in state)

    def bridge_position(self) -> float:
        return float(self.data.qpos[self.qpos_index["bridge_x"]])

    def trolley_position(self) -> float:
        return float(self.data.qpos[self.qpos_index["trolley_y"]])

    def sway_angles(self) -> tuple[float, float]:
        """(theta_x, theta_y) in rad."""
        q = self.data.qpos
        return float(q[self.qpos_index["sway_x"]]), float(q[self.qpos_index["sway_y"]])

    def payload_position(self) -> np.ndarray:
        """World position of the payload in m (after mj_forward)."""
        return self.data.site_xpos[self.payload_site].copy()

    def pivot_position(self) -> np.ndarray:
        return self.data.site_xpos[self.pivot_site].copy()

    def generalized(self) -> np.ndarray:
        """[x, y, theta_x, theta_y, x_dot, y_dot, theta_x_dot, theta_y_dot], the
        coordinate order of :mod:`crane_mj.analytic`."""
        q, v = self.data.qpos, self.data.qvel
        qi, di = self.qpos_index, self.dof_index
        names = ("bridge_x", "trolley_y", "sway_x", "sway_y")
        return np.array([q[qi[n]] for n in names] + [v[di[n]] for n in names])

    def set_generalized(self, s) -> None:
        names = ("bridge_x", "trolley_y", "sway_x", "sway_y")
        for k, n in enumerate(names):
            self.data.qpos[self.qpos_index[n]] = s[k]
            self.data.qvel[self.dof_index[n]] = s[4 + k]
