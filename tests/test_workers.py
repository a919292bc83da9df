"""reproduce and compare in worker processes: errors, interrupts, job caps,
and their results folder written as a whole."""

import json
import multiprocessing as mp
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from crane_mj.analysis import pool as workers
from crane_mj.analysis.pool import WorkerPool, capped_jobs
from crane_mj.cli import main

REALISTIC = Path(__file__).resolve().parent.parent / "scripts" / "scenarios" / "realistic.toml"
PROGRESS = re.compile(r"^\[\s*\d+/\d+\] ")


def _children(pid):
    """(pid, start time) of the processes whose parent is ``pid``, from /proc."""
    out = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            fields = Path(f"/proc/{entry}/stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            out.append((int(entry), fields[19]))
    return out


def _alive(child):
    pid, start = child
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return False
    return fields[19] == start and fields[0] != "Z"  # a zombie has ended (its reaper may be slow)


def _hidden(folder):
    return sorted(p.name for p in Path(folder).iterdir() if p.name.startswith("."))


def _old_results(folder):
    folder.mkdir()
    (folder / "report.md").write_text("old report\n")
    (folder / "notes.txt").write_text("mine\n")
    return {p.name: p.read_text() for p in folder.iterdir()}


# -- 1. a worker's divergence ---------------------------------------------------

@pytest.mark.parametrize("jobs", ["1", "2"])
def test_divergence_in_a_worker_is_one_line_exit_3_and_no_output(tmp_path, capsys, jobs):
    fresh, kept = tmp_path / "new" / "res", tmp_path / "kept"
    before = _old_results(kept)
    for out in (fresh, kept):
        assert main(["reproduce", "--white-power", "1e30", "--duration", "1", "--jobs", jobs, "--out", str(out)]) == 3
        err = capsys.readouterr().err.splitlines()
        others = [line for line in err if not PROGRESS.match(line)]
        assert len(others) == 1, err
        # The case, the time and the cause, in one line.
        assert re.match(r"^crane-mj: diverged: [a-z-]+/[xy]/white( seed \d+)? at t = \d+\.\d+ s: .*(Nan|unstable|diverg)", others[0]), others[0]
    assert not (tmp_path / "new").exists()  # the folders it created for the output are gone again
    assert {p.name: p.read_text() for p in kept.iterdir()} == before
    assert _hidden(tmp_path) == [] and mp.active_children() == []


# -- 2. interrupts --------------------------------------------------------------

def _interrupt(tmp_path, argv, signum, started):
    out = tmp_path / "res"
    before = _old_results(out)
    err_path = tmp_path / "stderr.txt"
    with open(err_path, "w") as err:
        # SIGINT back to its default, in case the tests themselves run with it ignored (a background job).
        proc = subprocess.Popen([sys.executable, "-m", "crane_mj", *argv, "--out", str(out)], stderr=err,
                                stdout=subprocess.DEVNULL, cwd=tmp_path,
                                preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        deadline = time.monotonic() + 60
        while not started(err_path.read_text(), _children(proc.pid)):
            assert proc.poll() is None, err_path.read_text()
            assert time.monotonic() < deadline, "never started"
            time.sleep(0.05)
        kids = _children(proc.pid)
        assert kids  # the workers are running
        t0 = time.monotonic()
        proc.send_signal(signum)
        rc = proc.wait(10)
        took = time.monotonic() - t0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert rc == 130, err_path.read_text()
    assert took < 3.0, took
    deadline = time.monotonic() + 2
    while any(_alive(k) for k in kids) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not any(_alive(k) for k in kids), "a worker outlived the parent"
    assert err_path.read_text().splitlines()[-1] == "crane-mj: interrupted"
    assert {p.name: p.read_text() for p in out.iterdir()} == before  # the old results, untouched
    assert _hidden(out) == [] and _hidden(tmp_path) == []  # no temporary file or folder left


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_reproduce_stops_at_a_signal(tmp_path, signum):
    _interrupt(tmp_path, ["reproduce", "--jobs", "2"], signum, lambda err, kids: re.search(r"\[ *1/\d+\]", err))


def test_compare_stops_at_a_signal(tmp_path):
    t = []

    def started(err, kids):  # both workers up and a moment into their runs
        if len(kids) >= 2 and not t:
            t.append(time.monotonic())
        return bool(t) and time.monotonic() - t[0] > 0.5

    _interrupt(tmp_path, ["compare", str(REALISTIC), "--jobs", "2"], signal.SIGINT, started)


def _fail_after(seconds):
    time.sleep(seconds)
    raise ValueError(f"failed after {seconds} s")


def test_pool_ends_its_workers_at_an_error_or_interrupt():
    sigterm = signal.getsignal(signal.SIGTERM)
    t0 = time.monotonic()
    with pytest.raises(ValueError, match="failed after 0.2 s"):
        with WorkerPool(2) as pool:
            list(pool.run([(_fail_after, 0.2)] + [(time.sleep, 30)] * 5))
    assert time.monotonic() - t0 < 3 and mp.active_children() == []
    # An interrupt in the loop's body, not in the pool's wait: still every worker ended.
    with pytest.raises(KeyboardInterrupt):
        with WorkerPool(2) as pool:
            for _ in pool.run([(time.sleep, 0.01), (time.sleep, 30), (time.sleep, 30)]):
                raise KeyboardInterrupt
    assert time.monotonic() - t0 < 6 and mp.active_children() == []
    assert signal.getsignal(signal.SIGTERM) is sigterm  # the handler put back
    with WorkerPool(2) as pool:
        assert pool.map([(pow, 2, 3), (pow, 3, 2)]) == [8, 9]
    assert mp.active_children() == []


WORKERS_OF_A_KILLED_PARENT = """
import sys, time
from crane_mj.analysis.pool import WorkerPool
with WorkerPool(2) as pool:
    print("running", flush=True)
    list(pool.run([(time.sleep, 30)] * 2))
"""


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="PR_SET_PDEATHSIG is Linux's")
def test_workers_die_with_a_killed_parent(tmp_path):
    # Its scratch folder, which no one removes after a SIGKILL, in tmp_path.
    proc = subprocess.Popen([sys.executable, "-c", WORKERS_OF_A_KILLED_PARENT], stdout=subprocess.PIPE, text=True,
                            env={**os.environ, "TMPDIR": str(tmp_path)})
    try:
        assert proc.stdout.readline().strip() == "running"
        deadline = time.monotonic() + 20
        while len(_children(proc.pid)) < 2:
            assert time.monotonic() < deadline
            time.sleep(0.05)
        kids = _children(proc.pid)
        time.sleep(0.3)  # past the initializer
        proc.kill()  # no cleanup can run: the kernel ends the workers
        proc.wait()
    finally:
        if proc.poll() is None:
            proc.kill()
    deadline = time.monotonic() + 3
    while any(_alive(k) for k in kids) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not any(_alive(k) for k in kids)


# -- 3. --jobs capped; 4. the same bytes whatever the completion order ------------

def test_jobs_are_capped_at_tasks_and_cores(monkeypatch):
    monkeypatch.setattr(workers, "cpu_count", lambda: 4)
    assert capped_jobs(None, 30) == (4, None)
    assert capped_jobs(3, 30) == (3, None)
    assert capped_jobs(None, 2) == (2, None)
    n, note = capped_jobs(64, 30)
    assert n == 4 and "--jobs 64 capped at 4" in note
    n, note = capped_jobs(8, 3)
    assert n == 3 and "3 runs" in note


def test_reproduce_metrics_are_byte_identical_and_in_task_order(tmp_path, capsys, stub_figures):
    from crane_mj.analysis.reproduce import reproduce

    controllers = ("lqr",)  # six runs, on every core: they complete in no fixed order
    reproduce(tmp_path / "a", jobs=999, duration=1, controllers=controllers)
    err = capsys.readouterr().err
    assert f"--jobs 999 capped at {workers.cpu_count()}" in err
    assert f"with {workers.cpu_count()} process" in err
    reproduce(tmp_path / "b", jobs=999, duration=1, controllers=controllers, progress=False)
    assert capsys.readouterr().err == ""  # no note without progress
    a, b = (tmp_path / "a" / "metrics.json").read_bytes(), (tmp_path / "b" / "metrics.json").read_bytes()
    assert a == b
    order = [f"{c}/{ax}/{case}" for case in ("none", "white", "sine") for ax in ("x", "y") for c in controllers]
    assert list(json.loads(a)["runs"]) == order
    assert _hidden(tmp_path) == [] and _hidden(tmp_path / "a") == []


def test_compare_rewrites_its_folder_as_a_whole(tmp_path, capsys, stub_figures):
    # The thesis's crane: twelve runs finishing in no fixed order (the realistic
    # crane's planner and MPC rows are compared in test_beyond and test_mpc).
    scenario = tmp_path / "s.toml"
    scenario.write_text("[sim]\nduration = 0.5\n")
    out = tmp_path / "cmp"
    argv = ["compare", str(scenario), "--out", str(out)]
    assert main([*argv, "--jobs", "2"]) == 0
    first = (out / "metrics.json").read_bytes()
    keys = list(json.loads(first)["runs"])
    assert keys[:4] == ["servo/none", "servo/zvd", "lqr/none", "lqr/zvd"]
    (out / "notes.txt").write_text("mine\n")
    (out / "report.md").write_text("stale\n")
    assert main([*argv, "--jobs", "1"]) == 0
    assert (out / "metrics.json").read_bytes() == first  # the same bytes, another completion order
    assert (out / "notes.txt").read_text() == "mine\n"  # what is not ours stays
    assert (out / "report.md").read_text() != "stale\n"
    assert _hidden(tmp_path) == [] and _hidden(out) == []


IDLE_FACTORY = """
import crane_mj as cm

class Idle(cm.CraneController):  # holds both drives at zero force
    def __call__(self, t, sx, sy, rope, rx, ry):
        return [0.0, 0.0]

def factory(scenario):
    return Idle()
"""


def test_compare_runs_the_chosen_controllers_and_a_users_factory(tmp_path, stub_figures):
    # --controllers picks the rows, in its order, repeats dropped; a factory runs
    # shaped and unshaped like a feedback law and is its own row (the idle one
    # never pushes: zero peak force, while LQR's is not).
    (tmp_path / "idle.py").write_text(IDLE_FACTORY)
    scenario = tmp_path / "s.toml"
    scenario.write_text("[sim]\nduration = 0.5\n")
    own = f"{tmp_path / 'idle.py'}:factory"
    out = tmp_path / "cmp"
    assert main(["compare", str(scenario), "--out", str(out), "--jobs", "1", "--controllers", f"{own},lqr,{own}"]) == 0
    runs = json.loads((out / "metrics.json").read_text())["runs"]
    assert list(runs) == [f"{own}/none", f"{own}/zvd", "lqr/none", "lqr/zvd"]
    assert runs[f"{own}/none"]["x"]["u_peak"] == 0.0 and runs["lqr/none"]["x"]["u_peak"] > 1e3
    report = (out / "report.md").read_text()
    assert f"Not analysed, {own}: a user's factory" in report and "| LQR | x | yes" in report  # the margins table has LQR alone
    assert "planner's own optimum" not in report and "need force-mode drives" not in report  # no planner chosen


def test_a_users_factory_failing_in_a_compare_worker_is_one_line_and_no_folder(tmp_path, capsys):
    # A factory's controller raising inside a pool worker: exit 2, its error with file and line on the
    # last line, no traceback, and the results folder not half-written.
    (tmp_path / "bad.py").write_text(IDLE_FACTORY.replace("return [0.0, 0.0]", 'raise RuntimeError("boom")'))
    scenario = tmp_path / "s.toml"
    scenario.write_text("[sim]\nduration = 0.5\n")
    out = tmp_path / "cmp"
    argv = ["compare", str(scenario), "--out", str(out), "--jobs", "2", "--controllers", f"lqr,{tmp_path / 'bad.py'}:factory"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and "RuntimeError: boom" in err.strip().splitlines()[-1] and "bad.py:" in err
    assert not out.exists() and _hidden(tmp_path) == []


@pytest.mark.parametrize("argv, message", [
    (["--controllers", "lqr,bogus"], "--controllers: unknown controller 'bogus'; allowed: none, lqr,"),
    (["--controllers", " , "], "--controllers: give at least one controller name"),
    (["--controllers", "servo", "--sensing", "kalman"], "--sensing runs the feedback controllers on each estimate"),
    (["--controllers", "lqr,nofile.py:factory"], "controller 'nofile.py:factory': no file nofile.py"),
])
def test_compare_refuses_a_bad_controller_list_in_one_line(tmp_path, capsys, monkeypatch, argv, message):
    monkeypatch.chdir(tmp_path)  # the missing factory file is looked for here
    scenario = tmp_path / "s.toml"
    scenario.write_text("[sim]\nduration = 0.5\n")
    assert main(["compare", str(scenario), "--out", str(tmp_path / "cmp"), *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0], err
    assert not (tmp_path / "cmp").exists()


def test_a_single_run_stops_at_sigterm_and_leaves_no_files(tmp_path):
    # SIGTERM unwinds a plain run as Ctrl-C does: exit 130, no temporary outputs.
    proc = subprocess.Popen([sys.executable, "-m", "crane_mj", "run", "--set", "sim.duration=300", "--csv", "a.csv"],
                            cwd=tmp_path, stderr=subprocess.PIPE, text=True)
    first = proc.stderr.readline()  # the first progress line: the run is under way
    assert first.startswith("run: "), first
    t0 = time.perf_counter()
    proc.send_signal(signal.SIGTERM)
    rest = proc.communicate(timeout=10)[1]
    assert proc.returncode == 130 and time.perf_counter() - t0 < 3.0 and "interrupted" in rest
    assert list(tmp_path.iterdir()) == []


# -- 5. calls submitted while others run: priority, and errors from them ----------

def _named(name):
    time.sleep(0.02)
    return name


def test_a_priority_call_runs_before_the_calls_waiting():
    # One worker: completion order is run order. When n0's result is in, n1 runs and n2
    # waits in the executor (AHEAD = 1); p, submitted then with priority, comes next,
    # before n3..n5, which wait in the pool's queue. Without priority it would be last.
    order = []
    with WorkerPool(1) as pool:
        for k in range(6):
            pool.submit(_named, f"n{k}")
        for _, name in pool.results():
            order.append(name)
            if name == "n0":
                pool.submit(_named, "p", priority=True)
                pool.submit(_named, "q")  # without priority: behind every earlier one
                pool.submit(_named, "p2", priority=True)  # behind p, ahead of n3
    assert workers.AHEAD == 1
    assert order == ["n0", "n1", "n2", "p", "p2", "n3", "n4", "n5", "q"]
    assert mp.active_children() == []


def test_run_refuses_a_busy_pool_and_a_failing_priority_call_ends_the_pool():
    with WorkerPool(2) as pool:
        pool.submit(time.sleep, 0.01)
        with pytest.raises(RuntimeError, match="idle pool"):
            list(pool.run([(pow, 2, 3)]))
        assert [r for _, r in pool.results()] == [None]
    left = []
    with pytest.raises(ValueError, match="failed after 0.01 s") as err:
        with WorkerPool(1) as pool:
            for k in range(8):
                pool.submit(_named, f"n{k}")
            try:
                for _, name in pool.results():
                    if name == "n0":
                        pool.submit(_fail_after, 0.01, priority=True)  # runs third, after n1 and n2
            except ValueError:
                left.append(pool.pending())
                raise
    assert isinstance(err.value.__cause__, workers.WorkerTraceback) and "_fail_after" in str(err.value.__cause__)
    assert left == [5]  # n3..n7 not run to completion (n3 may have been handed to the executor): the pool stopped at the error
    assert mp.active_children() == []
