"""Mutation check: apply deliberate mistakes to the code one at a time and
see whether the tests catch each.

Every mutant is a source text replacement (file, old text, new text: the
old text must occur exactly once) and the test files that should catch it.
For each mutant the repository's tracked (and untracked, not ignored) files
are copied into a temporary folder, the replacement is made there (the
working tree is never touched), and the listed tests run in that copy with
``pytest -x``; a mutant is *killed* when they fail (or time out), *survives*
when they pass, and is *stale* when its old text is no longer in the file
(the code moved on: update the list). Before any mutant, the listed tests
must collect on the unmutated tree (a broken test file would "kill" every
mutant that lists it): otherwise exit 2, naming it. Every mutant here changes behaviour;
the kill ratio is killed / (killed + survived).

    python scripts/mutants.py                 # all, one at a time
    python scripts/mutants.py --jobs 2        # two at a time
    python scripts/mutants.py --only kalman-process-noise-halved plant-coulomb-halved
    python scripts/mutants.py --area sensing  # one area
    python scripts/mutants.py --list          # the mutants, and whether each still applies

Prints one line per mutant and the ratio; ``--markdown FILE`` writes the
table of survivors and the figure (for docs/reliability.md); exit status 1
when the ratio is below ``--target`` (0.95), 2 for bad arguments or stale
mutants with ``--strict``.
"""

from __future__ import annotations

import argparse
import concurrent.futures
import dataclasses
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


@dataclasses.dataclass(frozen=True)
class Mutant:
    name: str
    area: str
    file: str
    edits: tuple[tuple[str, str], ...]  # (old, new) pairs, each old text once in the file
    tests: tuple[str, ...]  # test files or node ids, relative to the repository

    def apply(self, text: str) -> str | None:
        """The mutated text, or None if an old text is not exactly once in it."""
        for old, new in self.edits:
            if text.count(old) != 1:
                return None
            text = text.replace(old, new)
        return text


def M(name, area, file, old, new, *tests):
    edits = tuple(zip(old, new)) if isinstance(old, tuple) else ((old, new),)
    return Mutant(name, area, file, edits, tuple(f"tests/{t}" if not t.startswith("tests/") else t for t in tests))


DRIVE = ("test_pins_drive.py", "test_beyond.py")
KALMAN = ("test_pins_kalman.py", "test_sensing.py")
PLANNED = ("test_pins_planned.py", "test_mpc.py")
STEP = ("test_pins_metrics.py", "test_validation.py", "test_outputs.py")
NOISE = ("test_pins_noise.py", "test_scenarios.py", "test_noise.py")  # white_noise's std: test_scenarios

MUTANTS: list[Mutant] = [
    # ---- plant: what MuJoCo compiles -------------------------------------------------
    M("plant-gravity", "plant", "crane_mj/plant/model.py", "spec.option.gravity = [0.0, 0.0, -c.gravity]",
      "spec.option.gravity = [0.0, 0.0, -0.99 * c.gravity]", "test_plant.py"),
    M("plant-ctrlrange-half", "plant", "crane_mj/plant/model.py", "act.ctrlrange = [-m.force_limit, m.force_limit]",
      "act.ctrlrange = [-0.5 * m.force_limit, 0.5 * m.force_limit]", *DRIVE),
    M("plant-tighter-limit-looser", "plant", "crane_mj/scenario/sections.py", "return min(limits) if limits else None",
      "return max(limits) if limits else None", *DRIVE),
    M("plant-viscous-half", "plant", "crane_mj/plant/model.py", "slide.damping = [m.viscous, 0.0, 0.0]",
      "slide.damping = [0.5 * m.viscous, 0.0, 0.0]", *DRIVE),
    M("plant-coulomb-half", "plant", "crane_mj/plant/model.py", "slide.frictionloss = m.coulomb",
      "slide.frictionloss = 0.5 * m.coulomb", *DRIVE),
    M("plant-delay-rounded-down", "plant", "crane_mj/plant/plant.py", "return max(1, int(math.ceil(steps - 1e-9)))",
      "return max(1, int(math.floor(steps + 1e-9)))", *DRIVE),
    M("plant-hoist-damping", "plant", "crane_mj/plant/plant.py",
      "self.payload_mass * 2.0 * self.bandwidth", "self.payload_mass * 1.0 * self.bandwidth", "test_beyond.py"),
    # ---- the analytic model ------------------------------------------------------------
    M("analytic-coupling", "analytic", "crane_mj/plant/analytic.py", "[0.0, 0.0, m * g / M, 0.0]",
      "[0.0, 0.0, m * g / (M + m), 0.0]", "test_plant.py"),
    M("analytic-pendulum", "analytic", "crane_mj/plant/analytic.py", "[0.0, 0.0, -(m + M) * g / (M * l), 0.0]",
      "[0.0, 0.0, -M * g / (M * l), 0.0]", "test_plant.py"),
    M("analytic-input-sign", "analytic", "crane_mj/plant/analytic.py", "[0.0], [-1.0 / (M * l)]]",
      "[0.0], [1.0 / (M * l)]]", "test_plant.py"),
    # ---- the tick, the lag, the governor, the speed loop --------------------------------
    M("tick-off-by-one", "tick", "crane_mj/sim/tick.py",
      "if every or j % ratio == 0:\n                    law(j, i)\n                try:",
      "if every or j % ratio == 1:\n                    law(j, i)\n                try:",
      "test_controllers.py", "test_loop.py", "test_tick.py"),
    M("lag-actearly-off", "lag", "crane_mj/plant/model.py", "act.actearly = True", "act.actearly = False",
      "test_beyond.py"),
    M("lag-time-constant", "lag", "crane_mj/plant/model.py", "act.dynprm[0] = m.lag_time_constant",
      "act.dynprm[0] = 1.1 * m.lag_time_constant", "test_beyond.py"),
    M("lag-second-order-damping", "lag", "crane_mj/sim/hooks.py", "- 2.0 * self.z * w * self.du",
      "- 1.0 * self.z * w * self.du", "test_beyond.py"),
    M("governor-from-90-percent", "drive", "crane_mj/sim/hooks.py", "if abs(v) < 0.98 * vmax:",
      "if abs(v) < 0.90 * vmax:", *DRIVE),
    M("governor-slow", "drive", "crane_mj/sim/hooks.py", "SPEED_GOVERNOR_TAU = 0.05", "SPEED_GOVERNOR_TAU = 0.5",
      *DRIVE),
    M("speed-loop-proportional", "drive", "crane_mj/sim/hooks.py", "self.kp, self.ki = 2.0 * bandwidth * moved_mass",
      "self.kp, self.ki = 1.0 * bandwidth * moved_mass", "test_speed_drive.py"),
    M("speed-loop-no-anti-windup", "drive", "crane_mj/sim/hooks.py",
      "if abs(force) < self.fmax or (force > 0) != (e > 0):", "if True:", "test_speed_drive.py"),
    # ---- wind and noise --------------------------------------------------------------------
    M("wind-drag-half", "wind", "crane_mj/plant/plant.py",
      "return 0.5 * self.air_density * self.drag_coefficient * self.area",
      "return 0.25 * self.air_density * self.drag_coefficient * self.area", "test_beyond.py"),
    M("wind-gust-shape", "wind", "crane_mj/sim/disturbance.py", "(1 - np.cos(2 * np.pi * s))",
      "(1 - np.cos(np.pi * s))", "test_beyond.py"),
    M("noise-filter-order", "noise", "crane_mj/sim/disturbance.py", "scipy.signal.butter(4, bandwidth",
      "scipy.signal.butter(2, bandwidth", *NOISE),
    M("noise-unnormalised", "noise", "crane_mj/sim/disturbance.py",
      "gain = np.sqrt(np.sum(scipy.signal.sosfilt(sos, impulse) ** 2))",
      "gain = np.sum(scipy.signal.sosfilt(sos, impulse) ** 2)", *NOISE),
    # ---- step metrics (the thesis's definitions) --------------------------------------------
    M("metric-rise-90", "step-metrics", "crane_mj/analysis/metrics.py", "(position - x0) / step >= 1.0)",
      "(position - x0) / step >= 0.9)", *STEP),
    M("metric-settling-band", "step-metrics", "crane_mj/analysis/metrics.py", "SETTLING_BAND = 0.02",
      "SETTLING_BAND = 0.05", *STEP),
    M("metric-mse-root", "step-metrics", "crane_mj/analysis/metrics.py",
      "return float(np.mean((np.asarray(reference) - np.asarray(position)) ** 2))",
      "return float(np.sqrt(np.mean((np.asarray(reference) - np.asarray(position)) ** 2)))", *STEP),
    M("metric-overshoot-direction", "step-metrics", "crane_mj/analysis/metrics.py",
      "direction = 1.0 if r >= x0 else -1.0\n    return float(max(0.0, np.max((position - r) * direction)))",
      "direction = 1.0\n    return float(max(0.0, np.max((position - r) * direction)))", *STEP),
    # ---- the buyer's and effort metrics -----------------------------------------------------
    M("metric-residual-window", "metrics", "crane_mj/analysis/metrics.py", "float(sway[t >= ts].max())",
      "float(sway[t > ts].max())", "test_pins_metrics.py", "test_outputs.py"),
    M("metric-chattering-normalisation", "metrics", "crane_mj/analysis/metrics.py",
      "np.abs(np.diff(u)).sum() / duration)", "np.abs(np.diff(u)).sum() / t[-1])",
      "test_pins_metrics.py", "test_outputs.py"),
    M("metric-chattering-per-sample", "metrics", "crane_mj/analysis/metrics.py",
      "np.abs(np.diff(u)).sum() / duration)", "np.abs(np.diff(u)).mean() * 1000.0)",
      "test_pins_metrics.py", "test_outputs.py"),
    M("metric-stop-speed", "metrics", "crane_mj/analysis/metrics.py", "STOP_SPEED = 0.02", "STOP_SPEED = 0.01",
      "test_pins_metrics.py", "test_beyond.py"),
    M("metric-payload-band", "metrics", "crane_mj/analysis/metrics.py", "PAYLOAD_BAND = 0.05", "PAYLOAD_BAND = 0.04",
      "test_beyond.py", "test_pins_metrics.py"),
    M("metric-energy-signed", "metrics", "crane_mj/analysis/metrics.py", "np.trapezoid(np.abs(u * velocity), t)",
      "np.trapezoid(u * velocity, t)", "test_pins_metrics.py", "test_outputs.py",
      "test_validation.py"),
    # ---- sensing and estimation -------------------------------------------------------------
    M("kalman-process-noise-halved", "sensing", "controllers/estimators.py",
      "Qc = np.diag([self.force_noise**2, self.payload_noise**2, 0.0])",
      "Qc = np.diag([0.5 * self.force_noise**2, self.payload_noise**2, 0.0])", *KALMAN),
    M("kalman-gate-without-sensor-variance", "sensing", "controllers/estimators.py",
      "self.gate2 * (P[ANGLE, ANGLE] + self.r_ang)", "self.gate2 * (P[ANGLE, ANGLE])", *KALMAN),
    M("kalman-no-initial-sway-uncertainty", "sensing", "controllers/estimators.py",
      "INITIAL_SWAY_STD = math.radians(3.0)", "INITIAL_SWAY_STD = 0.0", *KALMAN),
    M("kalman-disturbance-half-gain", "sensing", "controllers/estimators.py",
      "Aa[:4, 4] = B  # the estimated force", "Aa[:4, 4] = 0.5 * B  # the estimated force", *KALMAN),
    M("kalman-encoder-variance", "sensing", "controllers/covariance.py",
      "gains = (column / (column[0] + r)).T",
      "gains = (column / (column[0] + 4.0 * r)).T", *KALMAN),
    M("kalman-van-loan", "sensing", "controllers/estimators.py", "Qd = F[n:, n:].T @ F[:n, n:]",
      "Qd = F[n:, n:] @ F[:n, n:]", *KALMAN),
    M("kalman-replay-skipped", "sensing", "controllers/estimators.py",
      "for t in range(s + 1, self.k + 1):  # the replay", "for t in range(s + 1, s + 1):  # the replay", *KALMAN),
    M("sensing-latency-59", "sensing", "crane_mj/sim/sensing.py",
      "self.latency = int(round(s.sway_latency / period))", "self.latency = int(s.sway_latency / period)", *KALMAN),
    M("sensing-arrives-a-tick-early", "sensing", "crane_mj/sim/sensing.py",
      "self.queue.append((n + self.latency, n, sample))", "self.queue.append((n + self.latency - 1, n, sample))",
      *KALMAN),
    M("sensing-fused-as-current", "sensing", "crane_mj/sim/sensing.py",
      "f.sample_angle(sample[axis], self.queue[-1][0] - n)", "f.sample_angle(sample[axis], 0)", *KALMAN),
    M("kalman-branch-a-tick-late", "sensing", "controllers/estimators.py", "if due and due[0] <= self.k:",
      "if due and due[0] < self.k:", *KALMAN),
    M("sensing-quantiser", "sensing", "crane_mj/sim/sensing.py", "return resolution * round(value / resolution)",
      "return resolution * math.floor(value / resolution)", *KALMAN),
    # ---- the planner and the MPC ----------------------------------------------------------
    M("planner-force-fraction", "planner", "controllers/planned.py", "PLAN_FORCE_FRACTION = 0.85",
      "PLAN_FORCE_FRACTION = 0.9", *PLANNED),
    M("planner-speed-fraction", "planner", "controllers/planned.py", "PLAN_SPEED_FRACTION = 0.97",
      "PLAN_SPEED_FRACTION = 1.0", *PLANNED),
    M("planner-integral-weight", "planner", "controllers/planned.py", "INTEGRAL_WEIGHT = 1e8", "INTEGRAL_WEIGHT = 1e6",
      *PLANNED),
    # The one hoist plan (the servo's and the planner's): its ramp twice as long.
    M("planner-hoist-ramp-doubled", "planner", "crane_mj/sim/inputs.py",
      "h.target_length - l0, h.speed_limit, h.accel_limit)", "h.target_length - l0, h.speed_limit, 0.5 * h.accel_limit)",
      *PLANNED, "test_beyond.py"),
    M("mpc-force-bound-1.2", "mpc", "controllers/mpc.py",
      ("-np.ones(nu), np.zeros(2 * ns)", "np.ones(nu), np.full(2 * ns, np.inf)"),
      ("-1.2 * np.ones(nu), np.zeros(2 * ns)", "1.2 * np.ones(nu), np.full(2 * ns, np.inf)"), *PLANNED),
    # ---- controllers -------------------------------------------------------------------------
    M("smc-boundary-default", "controllers", "controllers/smc.py", "BOUNDARY_LAYER = 0.01", "BOUNDARY_LAYER = 0.02",
      "test_pins_metrics.py", "test_controllers.py"),
    M("smc-boundary-saturation", "controllers", "controllers/smc.py",
      "(1.0 if z > 1.0 else (-1.0 if z < -1.0 else z))", "(1.0 if z > 1.0 else (-1.0 if z < -1.0 else 0.5 * z))",
      "test_pins_metrics.py", "test_controllers.py"),
    # ---- the sweep's store ------------------------------------------------------------------
    M("sweep-key-without-version", "sweep", "crane_mj/analysis/sweep.py",
      'record = {"scenario": sc.to_json(), "version": version}', 'record = {"scenario": sc.to_json()}',
      "test_pins_sweep.py", "test_sweep.py"),
    M("sweep-resume-ignores-version", "sweep", "crane_mj/analysis/sweep.py",
      'not isinstance(stored, dict) or stored.get("version") != version', "not isinstance(stored, dict)",
      "test_pins_sweep.py", "test_sweep.py"),
]


def _tree_files() -> list[str]:
    out = subprocess.run(["git", "ls-files", "-co", "--exclude-standard", "-z"], cwd=ROOT, capture_output=True,
                         check=True).stdout.decode()
    return [p for p in out.split("\0") if p and (ROOT / p).is_file()]


def _copy_tree(dest: Path, files: list[str]) -> None:
    for rel in files:
        target = dest / rel
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / rel, target)
    # Installed, controllers/ and assets/ are crane_mj.controllers and crane_mj.assets
    # (pyproject's package-dir): in the copy, links make them so without an install.
    for name in ("controllers", "assets"):
        link = dest / "crane_mj" / name
        if not link.exists():
            link.symlink_to(Path("..") / name, target_is_directory=True)


def _env(copy: Path) -> dict:
    env = dict(os.environ)
    # The copy first on the path, before the editable install of the working tree
    # (its finder comes after the path's): tests and the commands they start import it.
    env["PYTHONPATH"] = os.pathsep.join([str(copy), *filter(None, [env.get("PYTHONPATH")])])
    env["PYTHONDONTWRITEBYTECODE"] = "1"
    env.setdefault("MUJOCO_GL", "egl")
    return env


def _check_import(copy: Path) -> None:
    code = "import crane_mj, crane_mj.controllers as c; print(crane_mj.__file__); print(c.__file__)"
    out = subprocess.run([sys.executable, "-c", code], cwd=copy, env=_env(copy), capture_output=True, text=True,
                         check=True).stdout.split()
    if not all(Path(p).resolve().is_relative_to(copy.resolve()) for p in out):
        raise SystemExit(f"mutants: the copy does not import itself ({out}); the check would test the working tree")


def check_collects(files: list[str], tests: list[str]) -> str | None:
    """Why the unmutated tree's ``tests`` do not collect, or None. A mutant
    counts as killed when pytest stops on an error, so a test file that is
    already broken would kill every mutant listing it: refuse instead."""
    with tempfile.TemporaryDirectory(prefix="crane-mj-mutant.") as tmp:
        copy = Path(tmp)
        _copy_tree(copy, files)
        _check_import(copy)
        cmd = [sys.executable, "-m", "pytest", "--collect-only", "-q", "-p", "no:cacheprovider", "-o", "addopts=",
               *tests]
        proc = subprocess.run(cmd, cwd=copy, env=_env(copy), capture_output=True, text=True)
    if proc.returncode == 0:
        return None
    errors = [ln for ln in proc.stdout.splitlines() if ln.startswith("ERROR")]
    return "; ".join(errors) or (proc.stdout.strip().splitlines() or [proc.stderr.strip()])[-1]


def run_one(mutant: Mutant, files: list[str], timeout: float) -> dict:
    """Copy, mutate, test: {"name", "status": killed|survived|timeout|stale, "seconds", "detail"}."""
    source = (ROOT / mutant.file).read_text()
    mutated = mutant.apply(source)
    if mutated is None:
        return {"name": mutant.name, "status": "stale", "seconds": 0.0, "detail": "old text not exactly once"}
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="crane-mj-mutant.") as tmp:
        copy = Path(tmp)
        _copy_tree(copy, files)
        _check_import(copy)
        (copy / mutant.file).write_text(mutated)
        cmd = [sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", "-o", "addopts=", *mutant.tests]
        try:
            proc = subprocess.run(cmd, cwd=copy, env=_env(copy), capture_output=True, text=True, timeout=timeout)
        except subprocess.TimeoutExpired:
            return {"name": mutant.name, "status": "timeout", "seconds": time.perf_counter() - t0, "detail": ""}
    seconds = time.perf_counter() - t0
    lines = proc.stdout.strip().splitlines()
    if proc.returncode == 0:
        return {"name": mutant.name, "status": "survived", "seconds": seconds, "detail": lines[-1] if lines else ""}
    if proc.returncode == 1:
        failed = next((ln for ln in lines if ln.startswith("FAILED")), lines[-1] if lines else "")
        return {"name": mutant.name, "status": "killed", "seconds": seconds, "detail": failed}
    # 2-4: interrupted, internal or usage error, no tests collected: the mutant broke the import.
    return {"name": mutant.name, "status": "killed", "seconds": seconds,
            "detail": f"pytest exit {proc.returncode}: " + (lines[-1] if lines else proc.stderr.strip()[-200:])}


def _markdown(results: list[dict], ratio: float, killed: int, counted: int) -> str:
    lines = [f"Kill ratio **{killed} / {counted} = {100 * ratio:.1f} %** of the behaviour-changing mutants of "
             f"`scripts/mutants.py` ({len(MUTANTS)} listed).", ""]
    survivors = [r for r in results if r["status"] == "survived"]
    stale = [r for r in results if r["status"] == "stale"]
    if survivors:
        lines += ["| surviving mutant | area | file |", "|---|---|---|"]
        by_name = {m.name: m for m in MUTANTS}
        lines += [f"| `{r['name']}` | {by_name[r['name']].area} | `{by_name[r['name']].file}` |" for r in survivors]
    else:
        lines.append("No mutant survived.")
    if stale:
        lines += ["", "Stale (the code moved on; not counted): " + ", ".join(f"`{r['name']}`" for r in stale)]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--only", nargs="+", metavar="NAME", help="run only these mutants")
    p.add_argument("--area", help="run only the mutants of this area")
    p.add_argument("--list", action="store_true", help="list the mutants and whether each applies; run nothing")
    p.add_argument("--jobs", type=int, default=1, help="mutants tested at once (default 1)")
    p.add_argument("--timeout", type=float, default=600.0, help="s per mutant's tests; past it the mutant counts as killed")
    p.add_argument("--target", type=float, default=0.95, help="kill ratio below which the exit status is 1")
    p.add_argument("--markdown", type=Path, help="write the figure and the survivors as markdown here")
    p.add_argument("--strict", action="store_true", help="exit 2 if a mutant is stale")
    args = p.parse_args(argv)
    names = {m.name for m in MUTANTS}
    if len(names) != len(MUTANTS):
        print("mutants: two mutants share a name", file=sys.stderr)
        return 2
    chosen = MUTANTS
    if args.only:
        unknown = sorted(set(args.only) - names)
        if unknown:
            print(f"mutants: unknown mutant {unknown[0]!r}; allowed: {', '.join(sorted(names))}", file=sys.stderr)
            return 2
        chosen = [m for m in MUTANTS if m.name in args.only]
    if args.area:
        areas = sorted({m.area for m in MUTANTS})
        if args.area not in areas:
            print(f"mutants: unknown area {args.area!r}; allowed: {', '.join(areas)}", file=sys.stderr)
            return 2
        chosen = [m for m in chosen if m.area == args.area]
    if args.jobs < 1:
        print(f"mutants: --jobs must be at least 1, got {args.jobs}", file=sys.stderr)
        return 2
    if args.list:
        for m in chosen:
            ok = m.apply((ROOT / m.file).read_text()) is not None
            print(f"{'ok   ' if ok else 'STALE'} {m.area:13s} {m.name:40s} {m.file}  <- {' '.join(m.tests)}")
        return 0
    files = _tree_files()
    broken = check_collects(files, sorted({t for m in chosen for t in m.tests}))
    if broken:
        print(f"mutants: the unmutated tests do not collect ({broken}): fix them or take them off the list",
              file=sys.stderr)
        return 2
    results = []
    with concurrent.futures.ThreadPoolExecutor(args.jobs) as pool:
        futures = {pool.submit(run_one, m, files, args.timeout): m for m in chosen}
        for fut in concurrent.futures.as_completed(futures):
            r = fut.result()
            results.append(r)
            print(f"{r['status']:8s} {r['seconds']:6.1f} s  {r['name']}  {r['detail'][:120]}", flush=True)
    order = {m.name: i for i, m in enumerate(MUTANTS)}
    results.sort(key=lambda r: order[r["name"]])
    killed = sum(r["status"] in ("killed", "timeout") for r in results)
    counted = sum(r["status"] != "stale" for r in results)
    ratio = killed / counted if counted else 1.0
    print(f"killed {killed} of {counted} behaviour-changing mutants ({100 * ratio:.1f} %)"
          + (f"; {len(results) - counted} stale" if counted < len(results) else ""))
    for r in results:
        if r["status"] == "survived":
            print(f"  survived: {r['name']}")
    if args.markdown:
        args.markdown.write_text(_markdown(results, ratio, killed, counted))
    if args.strict and counted < len(results):
        return 2
    return 0 if ratio >= args.target else 1


if __name__ == "__main__":
    sys.exit(main())
