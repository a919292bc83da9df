"""Scenarios: everything one simulation needs, from a TOML file plus
``--set SECTION.KEY=VALUE`` overrides, validated against one schema.

With no file the scenario is the thesis's x-axis LQR run: a 1 m set-point
step on x at t = 0 from rest, 30 s, RK4 at 1 ms, no disturbance.
"""

from __future__ import annotations

import copy
import math
import tomllib
from pathlib import Path

import controllers as ctl

from . import thesis
from .errors import UsageError
from .params import CRANE_KEYS, CraneParams

_P = CraneParams()

CONTROLLERS = ("none", *ctl.DESIGNS)
DISTURBANCE_KINDS = ("none", "white", "sine", "step")

# key: (kind, default, rule). kind: "num", "int", "str", "axes", "vec4";
# rule: "pos" (> 0), "nonneg" (>= 0), "any" (finite), a tuple of allowed strings.
SCHEMA = {
    "crane": {k: ("num", getattr(_P, k), "pos") for k in CRANE_KEYS},
    "sim": {
        "duration": ("num", 30.0, "pos"),
        "timestep": ("num", 0.001, "pos"),
        "control_period": ("num", None, "pos"),
    },
    "reference": {
        "x": ("num", 1.0, "any"), "y": ("num", 0.0, "any"),
        # Beyond the thesis: later set points [[t, x, y], ...] and the shape of each move.
        "waypoints": ("waypoints", [], None),
        "profile": ("str", "step", ("step", "smooth", "trapezoid")),
        "smooth_time": ("num", 10.0, "pos"),
    },
    "initial": {
        "x": ("num", 0.0, "any"), "y": ("num", 0.0, "any"),
        "x_dot": ("num", 0.0, "any"), "y_dot": ("num", 0.0, "any"),
        "sway_x_deg": ("num", 0.0, "angle"), "sway_y_deg": ("num", 0.0, "angle"),
        "sway_x_rate_deg": ("num", 0.0, "any"), "sway_y_rate_deg": ("num", 0.0, "any"),
    },
    "controller": {
        "name": ("str", "lqr", CONTROLLERS),
        "design_axis": ("str", "x", ("x", "own")),
        "design_payload_mass": ("num", None, "pos"),
        # Per-controller options (only the chosen controller's are accepted).
        "Q": ("vec4", None, "nonneg"), "R": ("num", None, "pos"), "Qs": ("vec4", None, "pos"),
        "eta0": ("num", None, "pos"), "eta1": ("num", None, "nonneg"), "phi": ("num", None, "pos"),
        "k1": ("num", None, "pos"), "k2": ("num", None, "pos"),
        "discretization": ("str", None, ("implicit", "explicit")), "horizon": ("num", None, "pos"),
        "bandwidth": ("num", None, "pos"), "damping": ("num", None, "pos"),
        "schedule": ("str", "off", ("off", "rope")),
        "schedule_lengths": ("numlist", [3.0, 5.0, 7.5, 10.0, 14.0, 20.0], "pos"),
    },
    "disturbance": {
        "kind": ("str", "none", DISTURBANCE_KINDS),
        "amplitude": ("num", thesis.SINE_AMPLITUDE, "any"),
        "frequency": ("num", thesis.SINE_FREQUENCY, "pos"),
        "phase": ("num", 0.0, "any"),
        "std": ("num", 1.0e4, "nonneg"),
        "bandwidth": ("num", 10.0, "pos"),
        "seed": ("int", 0, "nonneg"),
        "start": ("num", 0.0, "nonneg"),
        "axes": ("axes", ["x", "y"], None),
        "payload_force_x": ("num", 0.0, "any"),
        "payload_force_y": ("num", 0.0, "any"),
    },
    # ---- beyond the thesis: all off by default ----
    **{f"drive_{axis}": {
        "force_limit": ("num", None, "pos"), "speed_limit": ("num", None, "pos"), "accel_limit": ("num", None, "pos"),
        "lag": ("str", "none", ("none", "first", "second")), "time_constant": ("num", 0.1, "pos"),
        "natural_frequency": ("num", 10.0, "pos"), "damping_ratio": ("num", 0.7, "pos"), "delay": ("num", 0.0, "nonneg"),
    } for axis in ("x", "y")},
    "friction": {"viscous_x": ("num", 0.0, "nonneg"), "viscous_y": ("num", 0.0, "nonneg"),
                 "coulomb_x": ("num", 0.0, "nonneg"), "coulomb_y": ("num", 0.0, "nonneg")},
    "hoist": {"target_length": ("num", None, "pos"), "start": ("num", 0.0, "nonneg"), "speed_limit": ("num", 0.5, "pos"),
              "accel_limit": ("num", 0.2, "pos"), "force_limit": ("num", None, "pos")},
    "wind": {"speed": ("num", 0.0, "any"), "direction_deg": ("num", 0.0, "any"), "gust_speed": ("num", 0.0, "any"),
             "gust_start": ("num", 0.0, "nonneg"), "gust_duration": ("num", 10.0, "pos"),
             "drag_coefficient": ("num", 1.1, "pos"), "area": ("num", 15.7, "pos"), "air_density": ("num", 1.225, "pos")},
    "shaping": {"shaper": ("str", "none", ("none", "zv", "zvd", "ei")), "vtol": ("num", 0.05, "pos"),
                "frequency": ("str", "pendulum", ("pendulum", "coupled"))},
}

_CONTROLLER_KEYS = ("name", "design_axis", "design_payload_mass", "schedule", "schedule_lengths")


def defaults() -> dict:
    """The default scenario (thesis x-axis LQR run), fully resolved."""
    return {sec: {k: copy.deepcopy(spec[1]) for k, spec in keys.items()} for sec, keys in SCHEMA.items()}


def load_toml(path) -> dict:
    path = Path(path)
    if not path.is_file():
        raise UsageError(f"scenario file {path} does not exist")
    try:
        with path.open("rb") as f:
            return tomllib.load(f)
    except tomllib.TOMLDecodeError as exc:
        raise UsageError(f"scenario file {path} is not valid TOML: {exc}") from None


def _check_value(section, key, value):
    kind, _, rule = SCHEMA[section][key]
    name = f"{section}.{key}"
    if kind == "str":
        if not isinstance(value, str) or value not in rule:
            raise UsageError(f"{name} must be one of {', '.join(rule)}, got {value!r}")
        return value
    if kind == "axes":
        if isinstance(value, str):
            value = {"both": ["x", "y"]}.get(value, [value])
        if not isinstance(value, list) or not value or any(a not in ("x", "y") for a in value) or len(set(value)) != len(value):
            raise UsageError(f"{name} must be a list of distinct axes from x, y (or 'both'), got {value!r}")
        return list(value)
    if kind == "waypoints":
        if not isinstance(value, list) or not all(isinstance(w, list) and len(w) == 3 for w in value):
            raise UsageError(f"{name} must be a list of [t, x, y] triples, got {value!r}")
        points = [[_check_number(name, v, "any", "num") for v in w] for w in value]
        times = [p[0] for p in points]
        if any(t <= 0 for t in times) or any(b <= a for a, b in zip(times, times[1:])):
            raise UsageError(f"{name} times must be positive and increasing, got {times}")
        return points
    if kind == "numlist":
        if not isinstance(value, list) or len(value) < 2:
            raise UsageError(f"{name} must be a list of at least 2 numbers, got {value!r}")
        values = [_check_number(name, v, rule, "num") for v in value]
        if any(b <= a for a, b in zip(values, values[1:])):
            raise UsageError(f"{name} must increase, got {values}")
        return values
    if kind == "vec4":
        if not isinstance(value, list) or len(value) != 4:
            raise UsageError(f"{name} must be a list of 4 numbers (the diagonal), got {value!r}")
        return [_check_number(name, v, rule, "num") for v in value]
    return _check_number(name, value, rule, kind)


def _check_number(name, value, rule, kind):
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise UsageError(f"{name} must be a number, got {value!r}")
    if kind == "int" and not isinstance(value, int):
        raise UsageError(f"{name} must be a whole number, got {value!r}")
    if isinstance(value, float) and not math.isfinite(value):
        raise UsageError(f"{name} must be finite, got {value!r}")
    if rule == "pos" and value <= 0:
        raise UsageError(f"{name} must be positive, got {value!r}")
    if rule == "nonneg" and value < 0:
        raise UsageError(f"{name} must be non-negative, got {value!r}")
    if rule == "angle" and abs(value) >= 90:
        raise UsageError(f"{name} must be between -90 and 90 degrees, got {value!r}")
    return value if kind == "int" else float(value)


def _merge(base: dict, layer: dict, origin: str) -> None:
    if not isinstance(layer, dict):
        raise UsageError(f"{origin}: expected tables of keys")
    for section, table in layer.items():
        if section not in SCHEMA:
            raise UsageError(f"unknown section {section!r} in {origin}; allowed: {', '.join(SCHEMA)}")
        if not isinstance(table, dict):
            raise UsageError(f"[{section}] in {origin} must be a table of keys")
        for key, value in table.items():
            if key not in SCHEMA[section]:
                raise UsageError(f"unknown key {section}.{key} in {origin}; allowed: {', '.join(SCHEMA[section])}")
            base[section][key] = _check_value(section, key, value)


def resolve(*layers: tuple[dict, str]) -> dict:
    """Defaults, then each (mapping, origin) layer; validated as a whole.

    Raises :class:`UsageError` naming the key and what is allowed.
    """
    sc = defaults()
    for layer, origin in layers:
        _merge(sc, layer, origin)
    _check_consistency(sc)
    return sc


def _check_consistency(sc: dict) -> None:
    sim = sc["sim"]
    if sim["timestep"] > 0.1:
        raise UsageError(f"sim.timestep must be at most 0.1 s, got {sim['timestep']}")
    if sim["duration"] < sim["timestep"]:
        raise UsageError(f"sim.duration must be at least one timestep ({sim['timestep']} s), got {sim['duration']}")
    cp = sim["control_period"]
    if cp is not None:
        ratio = round(cp / sim["timestep"])
        if ratio < 1 or abs(ratio * sim["timestep"] - cp) > 1e-9 * cp:
            raise UsageError(f"sim.control_period must be an integer multiple of sim.timestep ({sim['timestep']} s), got {cp}")
    name = sc["controller"]["name"]
    allowed = () if name == "none" else tuple(o for o in ctl.design_options(name) if o in SCHEMA["controller"])
    for key, value in sc["controller"].items():
        if key in _CONTROLLER_KEYS or value is None:
            continue
        if key not in allowed:
            raise UsageError(
                f"controller.{key} is not an option of controller {name!r}; its options: {', '.join(allowed) or 'none'}"
            )
    ref = sc["reference"]
    for k, axis in enumerate(("x", "y")):
        moves = ref[axis] != sc["initial"][axis] or any(w[1 + k] != ref[axis] for w in ref["waypoints"])
        drive = sc[f"drive_{axis}"]
        if ref["profile"] == "trapezoid" and moves and (drive["speed_limit"] is None or drive["accel_limit"] is None):
            raise UsageError(f"reference.profile = \"trapezoid\" needs drive_{axis}.speed_limit and drive_{axis}.accel_limit")
    if sc["controller"]["schedule"] == "rope" and name == "none":
        raise UsageError("controller.schedule = \"rope\" needs a controller")
    d = sc["disturbance"]
    if d["kind"] == "white" and d["bandwidth"] >= 0.5 / sim["timestep"]:
        raise UsageError(
            f"disturbance.bandwidth must be below the Nyquist frequency {0.5 / sim['timestep']:g} Hz, got {d['bandwidth']}"
        )


def with_controller(sc: dict, name: str) -> dict:
    """A copy of a resolved scenario with controller ``name`` at its default
    options (the design axis and design payload are kept)."""
    if name == sc["controller"]["name"]:
        return sc
    if name not in CONTROLLERS:
        raise UsageError(f"unknown controller {name!r}; allowed: {', '.join(CONTROLLERS)}")
    out = copy.deepcopy(sc)
    keep = {k: sc["controller"][k] for k in _CONTROLLER_KEYS}
    out["controller"] = {**defaults()["controller"], **keep, "name": name}
    return out


def controller_options(sc: dict) -> dict:
    """The chosen controller's design options that the scenario sets."""
    return {k: v for k, v in sc["controller"].items() if k not in _CONTROLLER_KEYS and v is not None}


def crane_params(sc: dict) -> CraneParams:
    return CraneParams(**sc["crane"], timestep=sc["sim"]["timestep"])


def design_params(sc: dict) -> CraneParams:
    """The crane the controller is designed for (payload mismatch if set)."""
    p = crane_params(sc)
    m = sc["controller"]["design_payload_mass"]
    return p if m is None else p.replace(payload_mass=m)


# ---- presets: the thesis's runs ------------------------------------------------

THESIS_CONTROLLERS = ("lqr", "lqr-pid", "lqr-smc")
EXTRA_CONTROLLERS = ("smc-boundary", "smc-twisting")
THESIS_CASES = ("none", "white", "sine")

#: Default white-noise intensity of the reproduction (see the report for why).
WHITE_STD = 1.0e5  # N
WHITE_BANDWIDTH = 10.0  # Hz


def thesis_preset(controller: str, axis: str, case: str, *, white_std: float = WHITE_STD,
                  white_bandwidth: float = WHITE_BANDWIDTH, seed: int = 0, duration: float = 30.0) -> dict:
    """The scenario layer of one thesis run: 1 m step on ``axis``, the
    controller designed on the x-axis model, disturbance ``case`` on that axis."""
    if controller not in ctl.DESIGNS:
        raise UsageError(f"preset controller must be one of {', '.join(ctl.DESIGNS)}, got {controller!r}")
    if axis not in ("x", "y"):
        raise UsageError(f"preset axis must be x or y, got {axis!r}")
    if case not in THESIS_CASES:
        raise UsageError(f"preset disturbance must be one of {', '.join(THESIS_CASES)}, got {case!r}")
    layer = {
        "sim": {"duration": duration},
        "reference": {"x": 1.0 if axis == "x" else 0.0, "y": 1.0 if axis == "y" else 0.0},
        "controller": {"name": controller, "design_axis": "x"},
        "disturbance": {"kind": case, "axes": [axis]},
    }
    if case == "sine":
        layer["disturbance"].update(amplitude=thesis.SINE_AMPLITUDE, frequency=thesis.SINE_FREQUENCY)
    if case == "white":
        layer["disturbance"].update(std=white_std, bandwidth=white_bandwidth, seed=seed)
    return layer


def parse_preset(text: str) -> tuple[str, str, str]:
    parts = text.split("/")
    if len(parts) != 3:
        raise UsageError(f"--preset must be CONTROLLER/AXIS/DISTURBANCE, e.g. lqr/x/sine; got {text!r}")
    return parts[0], parts[1], parts[2]
