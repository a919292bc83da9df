"""The ``crane-mj`` command line."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from .errors import DivergenceError, UsageError, warnings_as_lines


def check_outputs(*paths, folders=()) -> None:
    """Refuse, before anything runs, output paths that cannot be written:
    a directory where a file goes, a parent that is a file or cannot be
    created or written, the same path twice."""
    seen = {}
    for folder in folders:
        if folder in ("-", "/dev/stdout"):
            raise UsageError(f"output folder {folder}: '-' means standard output, which cannot hold a folder of "
                             "results; name a folder (./- for one called '-')")
    stdout = [p for p in paths if p in ("-", "/dev/stdout")]
    if len(stdout) > 1:
        raise UsageError("only one output can go to standard output ('-')")
    for raw in [p for p in paths if p] + [f for f in folders if f]:
        if raw in stdout:
            continue  # standard output (crane_mj.io writes text there)
        path = Path(raw)
        key = os.path.realpath(path)  # one file through two names (a symlink) is the same path
        if key in seen:
            raise UsageError(f"output {raw} is given twice")
        seen[key] = raw
        is_folder = raw in folders
        if path.exists() and path.is_dir() != is_folder:
            raise UsageError(f"output {raw} is {'not ' if is_folder else ''}a directory")
        parent = path if is_folder else path.parent
        existing = parent
        while not existing.exists():
            existing = existing.parent
        if not existing.is_dir():
            raise UsageError(f"output {raw}: {existing} is a file, not a directory")
        if not _writable(existing):
            raise UsageError(f"output {raw}: {existing} is not writable")


def _writable(folder: Path) -> bool:
    """Whether a file can be made in ``folder`` (tried: os.access says yes to
    root on a read-only file system or in /sys)."""
    import tempfile

    try:
        fd, probe = tempfile.mkstemp(prefix=".crane-mj-probe.", dir=folder)
    except OSError:
        return False
    os.close(fd)
    os.unlink(probe)
    return True


class _Parser(argparse.ArgumentParser):
    """argparse with a one-line error and exit status 2, named by its
    subcommand (main adds the "crane-mj: error: " before it)."""

    def error(self, message):
        command = self.prog.removeprefix("crane-mj").strip()
        raise UsageError(f"{command}: {message}" if command else message)


EXIT_STATUSES = """exit status:
  0    success
  2    bad input: a scenario, option or output that cannot be used (one line on stderr, nothing written)
  3    the simulation diverged (when and why on stderr)
  130  interrupted (Ctrl-C or SIGTERM): temporary outputs removed; a sweep resumes where it stopped"""


def _add_linearize(sub):
    p = sub.add_parser("linearize", help="analytic vs MuJoCo linearisation at rest")
    p.add_argument("--axis", choices=("x", "y"), help="only this axis (default both)")
    p.add_argument("--set", action="append", default=[], metavar="crane.KEY=VALUE", help="override a crane parameter")
    p.add_argument("--json", metavar="PATH", help="write both linearisations as JSON")
    p.set_defaults(func=_cmd_linearize)


def _cmd_linearize(args) -> int:
    import numpy as np

    from .io import write_json
    from .plant import Plant, build_model
    from .plant.analytic import axis_matrices
    from .plant.double import double_axis_matrices, has_hook
    from .plant.linearize import linearize_double_model, linearize_model
    from .scenario import AXES, CraneParams, parse_overrides

    check_outputs(args.json)
    overrides = parse_overrides(args.set, allowed_sections=("crane",))
    params = CraneParams.from_mapping(overrides.get("crane", {}))
    axes = (args.axis,) if args.axis else AXES
    double = has_hook(params)
    model = build_model(Plant(crane=params))
    mujoco_lin = linearize_double_model(model) if double else linearize_model(model)
    analytic = double_axis_matrices if double else axis_matrices
    out = {"crane": params.to_mapping(), "model": "double pendulum" if double else "single pendulum",
           "analytic": {}, "mujoco": {}, "max_abs_difference": {}}
    name = ("the double pendulum, crane_mj.plant.double; state [x, x_dot, rope angle, rate, sling angle "
            "relative to the rope, rate]" if double else "thesis eq. 3.6")
    np.set_printoptions(precision=6, suppress=False, linewidth=120)
    for axis in axes:
        A, B = analytic(params, axis)
        Am, Bm = mujoco_lin[axis]
        diff = float(max(np.abs(A - Am).max(), np.abs(B - Bm).max()))
        out["analytic"][axis] = {"A": A.tolist(), "B": B.tolist()}
        out["mujoco"][axis] = {"A": Am.tolist(), "B": Bm.tolist()}
        out["max_abs_difference"][axis] = diff
        print(f"axis {axis} (driven mass {params.driven_mass(axis):g} kg)")
        print(f"  analytic A ({name}):\n" + _indent(A))
        print("  MuJoCo A (central differences of qacc):\n" + _indent(Am))
        print("  analytic B^T: " + np.array2string(B.ravel()))
        print("  MuJoCo B^T:   " + np.array2string(Bm.ravel()))
        print(f"  largest |difference|: {diff:.3e}")
    if args.json:
        write_json(args.json, out)
    return 0


def _indent(a) -> str:
    import numpy as np

    return "\n".join("    " + line for line in np.array2string(a).splitlines())


def _add_scenario_args(p):
    p.add_argument("scenario", nargs="?", metavar="SCENARIO.toml",
                   help="scenario file or shipped name (crane-mj scenarios; default: the thesis's x-axis LQR run)")
    p.add_argument("--preset", metavar="CTRL/AXIS/DIST", help="a thesis run, e.g. lqr/x/none, lqr-smc/y/sine, lqr-pid/x/white")
    p.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE", help="override one scenario key (repeatable)")


def resolve_scenario(args):
    """The scenario of the command line; its warnings (settings that cannot
    act within the run, CraneMJWarning) go to stderr, one line each."""
    from .scenario import load_scenario

    return load_scenario(args.scenario, args.set, preset=args.preset, label="--set")


def _add_media_args(p, video_required=False):
    p.add_argument("--rrd", metavar="PATH", help="save a rerun recording (.rrd)")
    if video_required:
        p.add_argument("--out", dest="video", required=True, metavar="PATH", help="video file, .mp4 (H.264) or .gif")
    else:
        p.add_argument("--video", metavar="PATH", help="render an offscreen video, .mp4 (H.264) or .gif")
    p.add_argument("--size", default="1280x720", metavar="WxH", help="video size (default 1280x720, multiples of 16)")
    p.add_argument("--fps", type=_positive(float), default=30.0, help="video frame rate (default 30)")
    p.add_argument("--camera", default="follow", help="follow (tracks the payload) or overview (default follow)")


def _check_media_args(args):
    """Validate video/recording options before any simulation runs."""
    if args.rrd and not args.rrd.lower().endswith(".rrd"):
        raise UsageError(f"--rrd path must end in .rrd, got {args.rrd}")
    if not args.video:
        return
    from .media.video import CAMERAS, default_gl_backend, parse_size  # only where a video is asked for

    default_gl_backend()  # before the simulation imports MuJoCo, so that the video renders in this process

    args.size = parse_size(args.size)
    if args.camera not in CAMERAS:
        raise UsageError(f"--camera must be one of {', '.join(CAMERAS)}, got {args.camera!r}")
    if args.fps > 240:
        raise UsageError(f"--fps must be at most 240, got {args.fps:g}")
    if not args.video.lower().endswith((".mp4", ".gif")):
        raise UsageError(f"video path must end in .mp4 or .gif, got {args.video}")


def _write_media(args, runs, *, rrd=None, video=None, quiet=False):
    """runs: [(group, label, Trajectory)] into ``rrd`` and ``video`` (default:
    the command line's paths), with the video's progress on stderr."""
    from .progress import Progress

    from .io import naming

    rrd = args.rrd if rrd is None else rrd
    video = args.video if video is None else video
    # A full disk's error names the user's output, not the set's temporary file.
    if rrd:
        from .media.record import write_recording

        with naming(args.rrd):
            write_recording(rrd, runs)
    if video:
        from .media.video import render_video

        with naming(args.video):
            render_video(video, [(label, traj) for _, label, traj in runs], size=args.size, fps=args.fps,
                         camera=args.camera, progress=None if quiet else Progress("video", "frames"),
                         charts=getattr(args, "charts", True), trace=getattr(args, "trace", False))


def _wrote(paths, quiet=False) -> None:
    """One line on stderr naming what was written, with its size."""
    if quiet:
        return
    done = [f"{p} ({_size(p)})" for p in paths if p and p not in ("-", "/dev/stdout")]
    if done:
        print("wrote " + ", ".join(done), file=sys.stderr)


def _size(path) -> str:
    n = float(Path(path).stat().st_size)
    for unit in ("B", "kB", "MB", "GB"):
        if n < 1000 or unit == "GB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1000
    return ""  # pragma: no cover


def _add_run(sub):
    p = sub.add_parser("run", help="run one scenario headless and report its metrics")
    _add_scenario_args(p)
    p.add_argument("--json", metavar="PATH", help="write the resolved scenario and the metrics")
    p.add_argument("--csv", metavar="PATH", help="write the trajectory, one row per recorded sample (every physics step unless sim.record_every)")
    p.add_argument("--parquet", metavar="PATH", help="write the trajectory as Parquet (float64 columns, units in the "
                   "field metadata); with --csv or --parquet and no --rrd/--video the run is streamed: any length in "
                   "bounded memory")
    p.add_argument("--quiet", action="store_true", help="print nothing on success")
    _add_controller_arg(p)
    _add_media_args(p)
    _add_chart_args(p)
    p.set_defaults(func=_cmd_run)


def _add_chart_args(p):
    p.add_argument("--no-charts", dest="charts", action="store_false",
                   help="videos without the strip charts (payload offset from the trolley, trolley position)")
    p.add_argument("--trace", action="store_true", help="videos: beside each chart, the payload's path seen from above")


def _add_controller_arg(p):
    p.add_argument("--controller", metavar="FILE.py:FACTORY", help="your own controller: the factory in a Python file "
                   "(or package.module:factory), called with the scenario; in place of controller.name")


def _add_render(sub):
    p = sub.add_parser("render", help="offscreen video of a scenario, several controllers side by side")
    _add_scenario_args(p)
    p.add_argument("--controllers", metavar="LIST", help="comma-separated controllers to tile (default: the scenario's); "
                   "built-in names or factories, file.py:factory")
    _add_controller_arg(p)
    _add_media_args(p, video_required=True)
    _add_chart_args(p)
    p.set_defaults(func=_cmd_render)


def _cmd_render(args) -> int:
    _check_media_args(args)  # first: before MuJoCo is imported, so that the video renders in this process
    check_outputs(args.rrd, args.video)
    from .analysis.simulate import simulate
    from .io import output_set

    from .sim.design import with_factory

    sc = resolve_scenario(args)
    if args.controller:
        sc = with_factory(sc, args.controller, "--controller")
    names = args.controllers.split(",") if args.controllers else [sc.controller.name]
    variants = []
    for name in names:
        try:
            variants.append((name, with_factory(sc, name) if ":" in name else sc.with_controller(name)))
        except UsageError as exc:
            raise UsageError(f"--controllers: {exc}") from None
    runs = [("", _label(name), simulate(one).trajectory) for name, one in variants]
    with output_set(args.rrd, args.video) as (rrd, video):
        _write_media(args, runs, rrd=rrd, video=video)
    _wrote((args.rrd, args.video))
    return 0


def _label(name: str) -> str:
    """A tile's or recording's label: the built-in's, or a factory's name."""
    from .labels import LABELS

    return name.rpartition(":")[2] if ":" in name else LABELS.get(name, name)


def _cmd_run(args) -> int:
    _check_media_args(args)  # first: before MuJoCo is imported, so that a video renders in this process
    check_outputs(args.json, args.csv, args.parquet, args.rrd, args.video)
    from .analysis.tables import metrics_table
    from .io import naming, output_set, write_json

    from .sim.design import with_factory

    sc = resolve_scenario(args)
    if args.controller:
        sc = with_factory(sc, args.controller, "--controller")
    from .progress import Progress

    progress = None if args.quiet else Progress("run")
    # Streamed when what is written is the samples alone (media need the whole trajectory).
    streamed = (args.csv or args.parquet) and not (args.rrd or args.video)
    result = None if streamed else _run_in_memory(sc, progress)
    name = sc.controller.name
    # The run's outputs are one set: written to temporary names, renamed together.
    with output_set(args.csv, args.parquet, args.json, args.rrd, args.video) as (csv, parquet, js, rrd, video):
        if streamed:
            from .analysis.simulate import simulate_streamed

            result = simulate_streamed(sc, parquet=parquet, csv=csv, progress=progress)
        else:
            _write_samples(result.trajectory, args, csv, parquet)
        if js:
            with naming(args.json):
                write_json(js, result.to_json())
        if not streamed:
            _write_media(args, [("", _label(name), result.trajectory)], rrd=rrd, video=video, quiet=args.quiet)
    _wrote((args.csv, args.parquet, args.json, args.rrd, args.video), args.quiet)
    if not args.quiet:
        c = sc.controller
        # With an output on standard output the summary goes to stderr, so a pipe gets the output alone.
        out = sys.stderr if any(p in ("-", "/dev/stdout") for p in (args.csv, args.json)) else sys.stdout
        print(f"controller {c.name} (designed on {'the x axis' if c.design_axis == 'x' else 'each axis'}), "
              f"disturbance {sc.disturbance.kind}, {sc.sim.duration:g} s", file=out)
        print(metrics_table(result.metrics), file=out)
    return 0


def _run_in_memory(sc, progress):
    from .analysis.simulate import simulate

    return simulate(sc, progress=progress)


def _write_samples(trajectory, args, csv, parquet) -> None:
    """An in-memory run's --csv and --parquet (to their temporary names)."""
    import numpy as np

    from .io import naming

    if csv:
        header, table = trajectory.table()
        with naming(args.csv):  # a full disk names the output, not a hidden temporary file
            np.savetxt(csv, table, delimiter=",", header=",".join(header), comments="", fmt="%.10g")
    if parquet:
        import pyarrow.parquet as pq

        with naming(args.parquet):
            pq.write_table(trajectory.to_arrow(), parquet)


def _positive(kind):
    def parse(text):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a positive {kind.__name__}, got {text!r}") from None
        if not value > 0:
            raise argparse.ArgumentTypeError(f"expected a positive {kind.__name__}, got {text!r}")
        return value
    return parse


def _add_reproduce(sub):
    from .scenario import presets as scn

    p = sub.add_parser("reproduce", help="the thesis's tables and figures on the MuJoCo model")
    p.add_argument("--out", default="results", metavar="DIR", help="output folder (default results/)")
    p.add_argument("--jobs", type=_positive(int), default=None, metavar="N", help="parallel processes (default: all cores)")
    p.add_argument("--white-model", choices=scn.WHITE_MODELS, default="bandlimited",
                   help="white-noise model: bandlimited (Simulink's block, the default) or filtered (Butterworth)")
    p.add_argument("--white-power", type=_positive(float), default=None, metavar="N2S",
                   help=f"band-limited noise power in N^2 s (default {scn.WHITE_POWER:g}, fitted)")
    p.add_argument("--white-sample-time", type=_positive(float), default=None, metavar="S",
                   help=f"band-limited noise sample time in s (default {scn.WHITE_SAMPLE_TIME:g}, fitted)")
    p.add_argument("--white-std", type=_positive(float), default=None, metavar="N",
                   help=f"filtered noise standard deviation in N (default {scn.WHITE_STD:g})")
    p.add_argument("--white-bandwidth", type=_positive(float), default=None, metavar="HZ",
                   help=f"filtered noise bandwidth in Hz (default {scn.WHITE_BANDWIDTH:g})")
    p.add_argument("--seed", type=int, default=0, help="white-noise seed of the main table (default 0)")
    p.add_argument("--noise-seeds", type=int, default=scn.NOISE_SEEDS, metavar="N",
                   help=f"seeds of the white-noise distribution, 0 for none (default {scn.NOISE_SEEDS}: "
                        "reproduce stays near 30 s on 2 cores)")
    p.add_argument("--duration", type=_positive(float), default=30.0, metavar="S", help="seconds per run (default 30, the thesis's)")
    _add_media_args(p)
    _add_format_arg(p)
    p.set_defaults(func=_cmd_reproduce)


def _cmd_reproduce(args) -> int:
    _check_media_args(args)  # first: before MuJoCo is imported, so that a video renders in this process
    from .analysis.reproduce import reproduce
    from .scenario import presets as scn

    options = {"bandlimited": ("--white-power", "--white-sample-time"), "filtered": ("--white-std", "--white-bandwidth")}
    for model, flags in options.items():
        for flag in flags:
            if model != args.white_model and getattr(args, flag[2:].replace("-", "_")) is not None:
                raise UsageError(f"{flag} is an option of --white-model {model}; this run's model is {args.white_model}")
    bandwidth = scn.WHITE_BANDWIDTH if args.white_bandwidth is None else args.white_bandwidth
    if bandwidth >= 500:
        raise UsageError(f"--white-bandwidth must be below the 500 Hz Nyquist limit of the 1 kHz loop, got {bandwidth:g}")
    sample_time = scn.WHITE_SAMPLE_TIME if args.white_sample_time is None else args.white_sample_time
    ratio = round(sample_time / 1e-3)
    if ratio < 1 or abs(ratio * 1e-3 - sample_time) > 1e-9 * sample_time:
        raise UsageError(f"--white-sample-time must be a whole number of the 1 ms physics step, got {sample_time:g} s")
    if args.seed < 0:
        raise UsageError(f"--seed must be non-negative, got {args.seed}")
    if args.noise_seeds < 0:
        raise UsageError(f"--noise-seeds must be non-negative (0: no distribution), got {args.noise_seeds}")
    check_outputs(args.rrd, args.video, folders=(args.out,))
    out = reproduce(args.out, jobs=args.jobs, white_model=args.white_model,
                    white_power=scn.WHITE_POWER if args.white_power is None else args.white_power,
                    white_sample_time=sample_time, white_std=scn.WHITE_STD if args.white_std is None else args.white_std,
                    white_bandwidth=bandwidth, seed=args.seed, noise_seeds=args.noise_seeds, duration=args.duration,
                    keep_trajectories=bool(args.rrd or args.video), fig_format=args.fig_format)
    if args.rrd or args.video:
        from .io import naming, output_set
        from .labels import LABELS
        from .progress import Progress

        trajs = out["trajectories"]
        with output_set(args.rrd, args.video) as (rrd, video):
            if rrd:  # every run, one tab per case and axis
                from .media.record import write_recording

                print(f"recording {len(trajs)} runs", file=sys.stderr)
                with naming(args.rrd):
                    write_recording(rrd, [(f"{case}_{axis}", LABELS.get(c, c), tr) for (c, axis, case), tr in trajs.items()])
            if video:  # the controllers side by side on the headline case (x axis, no disturbance)
                from .media.video import render_video

                runs = [(LABELS.get(c, c), tr) for (c, axis, case), tr in trajs.items() if axis == "x" and case == "none"]
                with naming(args.video):
                    render_video(video, runs, size=args.size, fps=args.fps, camera=args.camera,
                                 progress=Progress("video", "frames"))
        _wrote((args.rrd, args.video))
    return 0


def _add_format_arg(p):
    from .media.figures import FORMATS

    p.add_argument("--format", dest="fig_format", choices=FORMATS, default="png",
                   help="figure format: png (200 dpi, the default), svg or pdf")


def _add_compare(sub):
    p = sub.add_parser("compare", help="every controller on one scenario, with and without input shaping")
    p.add_argument("scenario", metavar="SCENARIO.toml", help="scenario file or shipped name (crane-mj scenarios)")
    p.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE", help="override one scenario key")
    p.add_argument("--out", default="results/compare", metavar="DIR", help="output folder (default results/compare)")
    p.add_argument("--shaper", choices=("zv", "zvd", "ei", "zv-zv", "zvd-zvd", "ei-ei"),
                   help="the shaper to compare against none (default: the scenario's, else zvd); zv-zv, zvd-zvd, ei-ei: "
                        "two-mode, for a crane with crane.hook_mass")
    p.add_argument("--jobs", type=_positive(int), default=None, metavar="N", help="parallel processes (default: all cores)")
    p.add_argument("--sensing", default="", metavar="EST,...",
                   help="also run every feedback controller on these estimates (kalman, sensorless, measured, perfect)")
    p.add_argument("--controllers", metavar="LIST", help="comma-separated controllers to compare: built-in names "
                   "(e.g. nmpc, lqr-double) or factories, file.py:factory (default: servo, the LQR and SMC laws, "
                   "planned, mpc)")
    _add_format_arg(p)
    p.set_defaults(func=_cmd_compare, preset=None)


def _cmd_compare(args) -> int:
    from .analysis.compare import compare

    check_outputs(folders=(args.out,))
    sensing = [e.strip() for e in args.sensing.split(",") if e.strip()]
    controllers = args.controllers.split(",") if args.controllers is not None else None
    compare(resolve_scenario(args), args.out, jobs=args.jobs, shaper=args.shaper, sensing=sensing, fig_format=args.fig_format,
            controllers=controllers)
    return 0


def _add_sweep(sub):
    p = sub.add_parser("sweep", help="one scenario over a grid or sample of any keys, for several controllers")
    p.add_argument("scenario", nargs="?", metavar="SCENARIO.toml",
                   help="scenario file or shipped name (crane-mj scenarios; default: the thesis's x-axis LQR run)")
    p.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE", help="override one scenario key (repeatable)")
    p.add_argument("--vary", action="append", default=[], metavar="SECTION.KEY=LO:HI:N|A,B,..",
                   help="a key to vary: N values from LO to HI, or a list (repeatable; LO:HI with a sampling --method)")
    p.add_argument("--controllers", metavar="LIST", help="comma-separated controllers, each on every point (default: the scenario's)")
    p.add_argument("--method", default="grid", help="grid (default), or random, sobol, lhs: --samples points in the LO:HI box")
    p.add_argument("--samples", type=_positive(int), metavar="N", help="points a sampling method draws")
    p.add_argument("--seed", type=int, default=0, help="seed of a sampling method (default 0)")
    p.add_argument("--axes", metavar="KEY,KEY", help="the two varied keys of the heat maps (default: the first two)")
    p.add_argument("--out", default="results/sweep", metavar="DIR", help="output folder (default results/sweep); "
                   "finished cases are kept in DIR/cases, and the same command resumes")
    p.add_argument("--jobs", type=_positive(int), default=None, metavar="N", help="local processes or dask workers (default: all cores)")
    p.add_argument("--engine", default="local", help="local (a process pool, default) or dask")
    p.add_argument("--address", metavar="HOST:PORT", help="the dask scheduler (default with --engine dask: a local cluster)")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.add_argument("--max-cases", type=_positive(int), default=None, metavar="N",
                   help="refuse a sweep of more cases than N (default 100000)")
    _add_format_arg(p)
    p.set_defaults(func=_cmd_sweep)


def _cmd_sweep(args) -> int:
    from .analysis.sweep import ENGINES, MAX_CASES, plan_sweep, run_sweep
    from .analysis.sweep_report import heatmap_axes

    if args.engine not in ENGINES:
        raise UsageError(f"--engine must be one of {', '.join(ENGINES)}, got {args.engine!r}")
    check_outputs(folders=(args.out,))
    controllers = [c.strip() for c in args.controllers.split(",")] if args.controllers else None
    plan = plan_sweep(args.scenario, args.set, args.vary, controllers=controllers, method=args.method, samples=args.samples,
                      seed=args.seed, max_cases=args.max_cases or MAX_CASES,
                      progress=None if args.quiet else _PlanProgress())
    heatmap_axes(plan, args.axes)
    run_sweep(plan, args.out, jobs=args.jobs, engine=args.engine, address=args.address, axes=args.axes, quiet=args.quiet,
              fig_format=args.fig_format)
    return 0


def _add_analyze(sub):
    p = sub.add_parser("analyze", help="margins, poles and robust range of each design on its linear model "
                       "(--confirm: the stability limits bisected on MuJoCo)")
    _add_scenario_args(p)
    p.add_argument("--controllers", metavar="LIST", help="comma-separated built-in controllers (default: the scenario's)")
    p.add_argument("--axis", choices=("x", "y"), help="only this axis (default both)")
    p.add_argument("--json", metavar="PATH", help="write the analysis as JSON")
    p.add_argument("--plots", metavar="DIR", help="write each loop's Bode and Nyquist plot into DIR")
    p.add_argument("--confirm", action="store_true", help="bisect the delay and gain limits on MuJoCo (minutes)")
    _add_format_arg(p)
    p.set_defaults(func=_cmd_analyze)


def _cmd_analyze(args) -> int:
    from .analysis.analyze_cli import run_analyze

    check_outputs(args.json, folders=(args.plots,) if args.plots else ())
    controllers = [c.strip() for c in args.controllers.split(",") if c.strip()] if args.controllers else None
    if args.controllers is not None and not controllers:
        raise UsageError("--controllers: give at least one controller name")
    return run_analyze(resolve_scenario(args), controllers, axes=(args.axis,) if args.axis else ("x", "y"),
                       json_path=args.json, plots=args.plots, confirm=args.confirm, fig_format=args.fig_format)


def _add_scenarios(sub):
    p = sub.add_parser("scenarios", help="list the shipped scenarios (each loads by name: crane-mj run realistic)")
    p.set_defaults(func=_cmd_scenarios)


def _cmd_scenarios(args) -> int:
    from .scenario.shipped import describe, shipped_scenarios

    found = shipped_scenarios()
    if not found:
        raise UsageError("no shipped scenarios found: the install lacks the crane_mj.scenarios package data")
    width = max(map(len, found))
    for name, item in found.items():
        print(f"{name:<{width}}  {describe(item)}")
    return 0


class _PlanProgress:
    """"sweep: N cases" as soon as the plan is counted, then the validation's
    progress (for a plan that takes more than two seconds)."""

    def __init__(self):
        self.bar = None

    def __call__(self, done: int, total: int) -> None:
        if self.bar is None:
            from .progress import Progress

            print(f"sweep: {total} case{'s' * (total != 1)}", file=sys.stderr, flush=True)
            self.bar = Progress("sweep: validating", "cases")
        self.bar(done, total)


def build_parser() -> argparse.ArgumentParser:
    from . import __version__

    parser = _Parser(prog="crane-mj", description="MuJoCo gantry crane: anti-sway control on nonlinear 3D physics",
                     epilog=EXIT_STATUSES, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--version", action="version", version=f"crane-mj {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    _add_linearize(sub)
    _add_run(sub)
    _add_reproduce(sub)
    _add_render(sub)
    _add_compare(sub)
    _add_sweep(sub)
    _add_analyze(sub)
    _add_scenarios(sub)
    return parser


def _interrupt(signum, frame):
    raise KeyboardInterrupt


def main(argv=None) -> int:
    import signal
    import threading

    # SIGTERM unwinds as Ctrl-C does: temporary outputs removed, exit 130.
    handle = threading.current_thread() is threading.main_thread() and signal.getsignal(signal.SIGTERM) is signal.SIG_DFL
    if handle:
        signal.signal(signal.SIGTERM, _interrupt)
    try:
        with warnings_as_lines():  # the library's CraneMJWarnings as "crane-mj: warning: ..." lines
            return _main(argv)
    finally:
        if handle:
            signal.signal(signal.SIGTERM, signal.SIG_DFL)


def _main(argv) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        if getattr(args, "video", None) or "mujoco" in sys.modules:
            return args.func(args)
        # Nothing will be rendered: MuJoCo need not load an OpenGL backend (an
        # osmesa or egl that is not installed must not break a run). Put the
        # user's setting back after, for a caller of main() in Python.
        saved = os.environ.get("MUJOCO_GL")
        os.environ["MUJOCO_GL"] = "disable"
        try:
            return args.func(args)
        finally:
            if saved is None:
                os.environ.pop("MUJOCO_GL", None)
            else:
                os.environ["MUJOCO_GL"] = saved
    except UsageError as exc:
        print(f"crane-mj: error: {exc}", file=sys.stderr)
        return 2
    except DivergenceError as exc:
        print(f"crane-mj: diverged: {exc}", file=sys.stderr)
        return 3
    except RuntimeError as exc:
        if "MUJOCO_GL" not in str(exc):
            raise
        # MuJoCo refuses to import with an unknown OpenGL backend name.
        print(f"crane-mj: error: {exc} (use egl, osmesa or glfw)", file=sys.stderr)
        return 2
    except OSError as exc:  # an output that could not be written after all (disk full, removed folder)
        where = f" {exc.filename}" if exc.filename else ""
        print(f"crane-mj: error: cannot write{where}: {exc.strerror or exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("crane-mj: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
