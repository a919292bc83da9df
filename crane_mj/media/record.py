"""Rerun recordings (.rrd) of recorded runs: the 3D crane, the payload's
trail, and every signal as time series, with a default blueprint.

Geometry comes from the compiled MuJoCo model (each body's geoms in its own
frame) and is logged once as static; only the body transforms and the signals
change over time, and they are sent in bulk as columns on the ``sim_time``
timeline (seconds). Several runs go under separate entity paths
(``/world/<run>``, ``/plots/<signal>/<run>``) so they share the same plots.
"""

from __future__ import annotations

import mujoco
import numpy as np
import rerun as rr
import rerun.blueprint as rrb
from scipy.spatial.transform import Rotation

from .io import atomic_path
from .model import build_model

#: (plot, unit, [(series name, signal key)]) of the time-series panels.
PLOTS = (
    ("position", "m", [("x", "x"), ("x_ref", "x_ref"), ("y", "y"), ("y_ref", "y_ref")]),
    ("velocity", "m/s", [("x_dot", "x_dot"), ("y_dot", "y_dot")]),
    ("sway", "deg", [("theta_x", "theta_x_deg"), ("theta_y", "theta_y_deg")]),
    ("sway_rate", "deg/s", [("theta_x_dot", "theta_x_dot_deg"), ("theta_y_dot", "theta_y_dot_deg")]),
    ("force", "N", [("u_x_command", "u_x_command"), ("u_x_applied", "u_x_applied"),
                    ("u_y_command", "u_y_command"), ("u_y_applied", "u_y_applied")]),
    ("sigma", "", [("sigma_x", "sigma_x"), ("sigma_y", "sigma_y")]),
)
_PALETTE = [(31, 119, 180), (214, 39, 40), (44, 160, 44), (148, 103, 189), (255, 127, 14), (140, 86, 75), (23, 190, 207)]
# 3D transforms are logged at this rate (Hz); signals at the physics rate.
_POSE_RATE = 50.0
_SMOOTH_RATE = 200.0


def _slug(name: str) -> str:
    return "".join(ch if ch.isalnum() or ch in "-_" else "_" for ch in name)


def _signals(traj) -> dict[str, np.ndarray]:
    s = traj.state
    out = {"x": s[:, 0], "x_dot": s[:, 1], "theta_x_deg": np.degrees(s[:, 2]), "theta_x_dot_deg": np.degrees(s[:, 3]),
           "y": s[:, 4], "y_dot": s[:, 5], "theta_y_deg": np.degrees(s[:, 6]), "theta_y_dot_deg": np.degrees(s[:, 7]),
           "x_ref": traj.reference[:, 0], "y_ref": traj.reference[:, 1],
           "u_x_command": traj.force_command[:, 0], "u_y_command": traj.force_command[:, 1],
           "u_x_applied": traj.force_applied[:, 0], "u_y_applied": traj.force_applied[:, 1],
           "sigma_x": traj.sigma[:, 0], "sigma_y": traj.sigma[:, 1]}
    return out


def _geoms(model: mujoco.MjModel, body: str):
    """Boxes, cylinders and line segments of ``body``'s geoms in its frame."""
    bid = model.body(body).id
    boxes, cyl, lines = [], [], []
    for g in range(model.ngeom):
        if model.geom_bodyid[g] != bid:
            continue
        pos, size = model.geom_pos[g], model.geom_size[g]
        quat = model.geom_quat[g][[1, 2, 3, 0]]  # MuJoCo wxyz -> rerun xyzw
        color = (model.geom_rgba[g] * 255).astype(np.uint8)
        kind = model.geom_type[g]
        if kind == mujoco.mjtGeom.mjGEOM_BOX:
            boxes.append((pos, size, quat, color))
        elif kind == mujoco.mjtGeom.mjGEOM_CYLINDER:
            cyl.append((pos, size, quat, color))
        elif kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
            axis = Rotation.from_quat(quat).apply([0.0, 0.0, size[1]])
            lines.append((np.array([pos - axis, pos + axis]), color))
    return boxes, cyl, lines


def _log_body_geometry(rec, path, model, body):
    """Static geometry of ``body`` under ``path``."""
    boxes, cyl, lines = _geoms(model, body)
    if boxes:
        rec.log(f"{path}/boxes", rr.Boxes3D(centers=[b[0] for b in boxes], half_sizes=[b[1] for b in boxes],
                                             quaternions=[b[2] for b in boxes], colors=[b[3] for b in boxes],
                                             fill_mode="solid"), static=True)
    if cyl:
        rec.log(f"{path}/cylinders", rr.Cylinders3D(lengths=[2 * c[1][1] for c in cyl], radii=[c[1][0] for c in cyl],
                                                     centers=[c[0] for c in cyl], quaternions=[c[2] for c in cyl],
                                                     colors=[c[3] for c in cyl]), static=True)
    if lines:
        rec.log(f"{path}/lines", rr.LineStrips3D([seg for seg, _ in lines], colors=[c for _, c in lines], radii=0.05), static=True)


def payload_quaternions(theta_x, theta_y) -> np.ndarray:
    """xyzw orientation of the payload body: the gimbal of assets/crane.xml,
    Rx(theta_y) then R_-y(theta_x), intrinsic."""
    return Rotation.from_euler("XY", np.column_stack([theta_y, -np.asarray(theta_x)])).as_quat()


def _log_run(rec, group, name, params, traj, color):
    model = build_model(params)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    root = f"/world/{group}{_slug(name)}"
    bridge, trolley, payload = f"{root}/bridge", f"{root}/bridge/trolley", f"{root}/bridge/trolley/payload"
    for path, body in ((bridge, "bridge"), (trolley, "trolley")):
        _log_body_geometry(rec, path, model, body)
    # Each run's container takes the run's colour, so overlaid cranes can be
    # told apart; container and rope sit on their own entities (hoisting moves them).
    boxes, _, lines = _geoms(model, "payload")
    rec.log(f"{payload}/load/boxes", rr.Boxes3D(centers=[b[0] for b in boxes], half_sizes=[b[1] for b in boxes],
                                                 quaternions=[b[2] for b in boxes], colors=[color] * len(boxes),
                                                 fill_mode="solid"), static=True)
    rec.log(f"{payload}/rope/lines", rr.LineStrips3D([seg for seg, _ in lines], colors=[c for _, c in lines], radii=0.05),
            static=True)
    t = traj.t
    stride = max(1, int(round(1.0 / (_POSE_RATE * (t[1] - t[0])))))
    sel = slice(None, None, stride)
    tc = [rr.TimeColumn("sim_time", duration=t[sel])]
    s = traj.state[sel]
    zeros = np.zeros(len(s))
    rec.send_columns(bridge, indexes=tc, columns=rr.Transform3D.columns(translation=np.column_stack([s[:, 0], zeros, zeros])))
    trolley_pos = model.body("trolley").pos
    rec.send_columns(trolley, indexes=tc, columns=rr.Transform3D.columns(
        translation=np.column_stack([zeros + trolley_pos[0], s[:, 4] + trolley_pos[1], zeros + trolley_pos[2]])))
    quats = payload_quaternions(s[:, 2], s[:, 6])
    rec.send_columns(payload, indexes=tc, columns=rr.Transform3D.columns(quaternion=quats))
    if traj.rope_length is not None:
        # Hoisting: the container slides along the rope and the rope stretches.
        extra = traj.rope_length[sel] - params.rope_length
        rec.send_columns(f"{payload}/load", indexes=tc,
                         columns=rr.Transform3D.columns(translation=np.column_stack([zeros, zeros, -extra])))
        drawn = params.rope_length - 1.4
        stretch = (drawn + extra) / drawn
        rec.send_columns(f"{payload}/rope", indexes=tc,
                         columns=rr.Transform3D.columns(scale=np.column_stack([zeros + 1, zeros + 1, stretch])))
    # The payload's trail in world coordinates (eq. 3.1 from the pivot).
    pivot0 = data.site("pivot").xpos.copy()
    l = traj.rope_lengths(params.rope_length)
    full = traj.state
    trail = np.column_stack([
        full[:, 0] + l * np.sin(full[:, 2]) + pivot0[0],
        full[:, 4] + l * np.cos(full[:, 2]) * np.sin(full[:, 6]) + pivot0[1],
        -l * np.cos(full[:, 2]) * np.cos(full[:, 6]) + pivot0[2],
    ])
    rec.log(f"{root}/trail", rr.LineStrips3D([trail[::10]], colors=[color], radii=0.04), static=True)
    rec.send_columns(f"{root}/payload_point", indexes=tc, columns=rr.Points3D.columns(positions=trail[sel]))
    rec.log(f"{root}/payload_point", rr.Points3D.from_fields(colors=[color], radii=[0.4]), static=True)

    signals = _signals(traj)
    smooth = slice(None, None, max(1, int(round(1.0 / (_SMOOTH_RATE * (t[1] - t[0]))))))
    for plot, _, series in PLOTS:
        for label, key in series:
            values = signals[key]
            # Leave out what carries nothing: no sliding variable, an axis
            # that never moved, an applied force equal to the command.
            if np.isnan(values).all() or not values.any():
                continue
            if key.endswith("_applied") and np.array_equal(values, signals[key.replace("_applied", "_command")]):
                continue
            # Forces and sliding variables keep every sample (chattering is a
            # 1 kHz signal); the smooth states are thinned to _SMOOTH_RATE.
            rows = slice(None) if plot in ("force", "sigma") else smooth
            path = f"/plots/{group}{plot}/{_slug(name)}/{label}"
            rec.send_columns(path, indexes=[rr.TimeColumn("sim_time", duration=t[rows])],
                             columns=rr.Scalars.columns(scalars=values[rows]))
            dashed = label.endswith("_ref") or label.endswith("_applied")
            rec.log(path, rr.SeriesLines(colors=[color], names=[f"{name} {label}"], widths=[1.0 if dashed else 1.5]), static=True)


def _panel(group: str, title: str):
    return rrb.Horizontal(
        rrb.Spatial3DView(origin=f"/world/{group}".rstrip("/"), name=f"{title} crane".strip()),
        rrb.Vertical(*[rrb.TimeSeriesView(origin=f"/plots/{group}{plot}", name=f"{plot} [{unit}]" if unit else plot)
                       for plot, unit, _ in PLOTS]),
        column_shares=[3, 2],
        name=title or "crane-mj",
    )


def blueprint(groups=("",)) -> rrb.Blueprint:
    """3D view beside the time-series panels; one tab per group of runs."""
    panels = [_panel(g, g.strip("/")) for g in groups]
    return rrb.Blueprint(panels[0] if len(panels) == 1 else rrb.Tabs(*panels), collapse_panels=True)


def write_recording(path, runs, *, application_id: str = "crane-mj") -> None:
    """Save runs into one .rrd file.

    ``runs``: [(name, CraneParams, Trajectory)] or [(group, name, CraneParams,
    Trajectory)]; a group (e.g. "none_x") gets its own entity subtree and tab.
    """
    runs = [r if len(r) == 4 else ("", *r) for r in runs]
    groups = list(dict.fromkeys(f"{_slug(g)}/" if g else "" for g, *_ in runs))
    rec = rr.RecordingStream(application_id)
    with atomic_path(path) as tmp:
        rec.save(str(tmp), default_blueprint=blueprint(groups))
        rec.log("/world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        model = build_model(runs[0][2])
        boxes, _, _ = _geoms(model, "world")
        for group in groups:
            rec.log(f"/world/{group}site/boxes", rr.Boxes3D(
                centers=[b[0] for b in boxes], half_sizes=[b[1] for b in boxes], quaternions=[b[2] for b in boxes],
                colors=[b[3] for b in boxes], fill_mode="solid"), static=True)
        colors = {}
        for group, name, params, traj in runs:
            color = colors.setdefault(name, _PALETTE[len(colors) % len(_PALETTE)])
            _log_run(rec, f"{_slug(group)}/" if group else "", name, params, traj, color)
        rec.flush()
        rec.disconnect()
