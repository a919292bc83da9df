"""The wheel: built from the repository, installed into a fresh virtual
environment, it carries controllers/, assets/ and scripts/scenarios/ as
crane_mj.controllers, crane_mj.assets and crane_mj.scenarios, nothing at the
top level but crane_mj; its crane-mj command runs a scenario from outside the
repository, lists the shipped scenarios and runs one by name, and the
README's Python snippets run there as written.

The fresh environment gets the dependencies (mujoco, numpy, ...) without
network by a .pth file naming the running environment's site-packages. A
plain path line in a .pth adds the folder to sys.path without processing the
.pth files inside it, so the editable install's finder
(__editable__.crane_mj-*.pth) stays inert there: crane_mj must come from the
wheel.
"""

from __future__ import annotations

import importlib.metadata
import importlib.util
import json
import os
import re
import shutil
import subprocess
import sys
import textwrap
import venv
import zipfile
from pathlib import Path

import pytest

# About 15 s: a wheel build (an isolated one fetches setuptools from the
# package registry), a fresh venv, a wheel install and one short run.
pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parent.parent
# Not copied into the build tree: a stale build/ or *.egg-info would leak
# into the wheel, and an in-tree build would write them into the checkout.
IGNORED = (".git", ".venv", "venv", "build", "dist", "*.egg-info", "__pycache__", ".pytest_cache", ".hypothesis",
           "results", "*.rrd", "*.mp4", "*.gif", "MUJOCO_LOG.TXT")
SCENARIOS = ROOT / "scripts" / "scenarios"
NETWORK_HINTS = ("NewConnectionError", "Network is unreachable", "Temporary failure in name resolution",
                 "No matching distribution found", "Could not find a version that satisfies", "ProxyError")


def _version(dist: str) -> tuple[int, ...] | None:
    try:
        raw = importlib.metadata.version(dist)
    except importlib.metadata.PackageNotFoundError:
        return None
    return tuple(int(p) for p in re.findall(r"\d+", raw)[:3])


def _can_build_without_isolation() -> bool:
    """The running environment's setuptools meets pyproject's setuptools>=68
    and can make wheels (bdist_wheel is in setuptools from 70.1, before that
    in the separate wheel package)."""
    setuptools = _version("setuptools")
    if setuptools is None or setuptools < (68,):
        return False
    return setuptools >= (70, 1) or importlib.util.find_spec("wheel") is not None


def _run(cmd, **kw) -> subprocess.CompletedProcess:
    kw.setdefault("timeout", 300)
    return subprocess.run([str(c) for c in cmd], capture_output=True, text=True, **kw)


def _clean_env() -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME", "VIRTUAL_ENV", "PIP_REQUIRE_VIRTUALENV")}
    env["PIP_DISABLE_PIP_VERSION_CHECK"] = "1"
    return env


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    tmp = tmp_path_factory.mktemp("wheel")
    src, out = tmp / "src", tmp / "dist"
    shutil.copytree(ROOT, src, ignore=shutil.ignore_patterns(*IGNORED))
    cmd = [sys.executable, "-m", "pip", "wheel", "--no-deps", "-w", out, src]
    isolated = not _can_build_without_isolation()
    if not isolated:
        cmd.insert(cmd.index("--no-deps"), "--no-build-isolation")
    proc = _run(cmd, env=_clean_env(), cwd=tmp)
    if proc.returncode != 0 and isolated and any(h in proc.stdout + proc.stderr for h in NETWORK_HINTS):
        pytest.skip("building the wheel needs setuptools>=70.1 (or wheel) here, or the package registry for an isolated build")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    wheels = list(out.glob("crane_mj-*.whl"))
    assert len(wheels) == 1, wheels
    return wheels[0]


def test_wheel_contents(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    for required in ("crane_mj/assets/crane.xml", "crane_mj/assets/scene.xml", "crane_mj/assets/__init__.py",
                     "crane_mj/controllers/__init__.py", "crane_mj/__init__.py", "crane_mj/cli.py",
                     "crane_mj/py.typed"):  # PEP 561 marker: type checkers read crane_mj's hints
        assert required in names, f"{required} missing from {wheel.name}"
    tops = {n.split("/", 1)[0] for n in names}
    assert "controllers" not in tops and "assets" not in tops, sorted(tops)
    dist_info = {t for t in tops if t.endswith(".dist-info")}
    assert tops - dist_info == {"crane_mj"}, f"the wheel installs more than crane_mj: {sorted(tops - dist_info)}"
    (top_level,) = [n for n in names if n.endswith(".dist-info/top_level.txt")] or [None]
    if top_level:
        assert zipfile.ZipFile(wheel).read(top_level).decode().split() == ["crane_mj"]
    # pyproject lists the packages by hand: every source module must be in it
    expected = {f"crane_mj/{p.relative_to(ROOT / 'crane_mj').as_posix()}" for p in (ROOT / "crane_mj").rglob("*.py")}
    expected |= {f"crane_mj/controllers/{p.relative_to(ROOT / 'controllers').as_posix()}" for p in (ROOT / "controllers").rglob("*.py")}
    expected |= {f"crane_mj/assets/{p.relative_to(ROOT / 'assets').as_posix()}" for p in (ROOT / "assets").glob("*.xml")}
    expected |= {f"crane_mj/scenarios/{p.name}" for p in SCENARIOS.iterdir() if p.suffix in (".toml", ".py")}
    missing = sorted(expected - names)
    assert not missing, f"source files missing from the wheel (pyproject [tool.setuptools] packages?): {missing}"


def _site_packages(prefix: Path) -> Path:
    code = "import sysconfig; print(sysconfig.get_paths()['purelib'])"
    return Path(_run([prefix / "bin" / "python", "-c", code], env=_clean_env()).stdout.strip())


@pytest.fixture(scope="module")
def fresh_venv(wheel, tmp_path_factory) -> Path:
    env_dir = tmp_path_factory.mktemp("fresh") / "venv"
    venv.EnvBuilder(with_pip=False, symlinks=os.name != "nt").create(env_dir)
    python = env_dir / "bin" / "python"
    # Install the wheel before the .pth exists, so pip cannot see the editable
    # crane-mj of the running environment (and offer to "upgrade" it there).
    proc = _run([sys.executable, "-m", "pip", "--python", python, "install", "--no-deps", "--no-index", wheel],
                env=_clean_env())
    assert proc.returncode == 0, proc.stdout + proc.stderr
    site = _site_packages(env_dir)
    parents = [p for p in sys.path if p.endswith("site-packages") and Path(p).is_dir()]
    assert parents, sys.path
    (site / "_crane_mj_test_deps.pth").write_text("".join(p + "\n" for p in parents))
    return env_dir


def test_installed_wheel_imports_from_itself(fresh_venv, tmp_path):
    code = (
        "import json, sys, importlib.resources\n"
        "import crane_mj, crane_mj.controllers, crane_mj.assets, mujoco\n"
        "res = importlib.resources.files('crane_mj.assets')\n"
        "try:\n"
        "    import controllers\n"
        "    top = controllers.__file__\n"
        "except ModuleNotFoundError:\n"
        "    top = None\n"
        "print(json.dumps({'crane_mj': crane_mj.__file__, 'controllers': crane_mj.controllers.__file__,\n"
        "    'assets': crane_mj.assets.__file__, 'xml': [res.joinpath(n).is_file() for n in ('crane.xml', 'scene.xml')],\n"
        "    'top_controllers': top, 'editable': [m for m in sys.modules if '__editable__' in m]}))\n"
    )
    proc = _run([fresh_venv / "bin" / "python", "-c", code], env=_clean_env(), cwd=tmp_path, timeout=120)
    assert proc.returncode == 0, proc.stderr
    got = json.loads(proc.stdout.strip().splitlines()[-1])
    prefix = str(fresh_venv.resolve())
    for key in ("crane_mj", "controllers", "assets"):
        assert str(Path(got[key]).resolve()).startswith(prefix), f"{key} imported from {got[key]}, not the fresh venv"
    assert got["xml"] == [True, True]
    assert got["top_controllers"] is None, f"a top-level controllers package is importable: {got['top_controllers']}"
    assert got["editable"] == []


def test_installed_command_runs_outside_the_repository(fresh_venv, tmp_path):
    cwd = tmp_path / "work"
    cwd.mkdir()
    proc = _run([fresh_venv / "bin" / "crane-mj", "run", "--quiet", "--set", "sim.duration=2"],
                env=_clean_env(), cwd=cwd, timeout=300)
    assert (proc.returncode, proc.stdout, proc.stderr) == (0, "", "")
    assert list(cwd.iterdir()) == [], "crane-mj run left files in the working directory"


def test_installed_wheel_ships_the_scenarios(fresh_venv, tmp_path):
    shipped = sorted(p.stem for p in SCENARIOS.glob("*.toml"))
    assert "realistic" in shipped
    proc = _run([fresh_venv / "bin" / "crane-mj", "scenarios"], env=_clean_env(), cwd=tmp_path, timeout=120)
    assert proc.returncode == 0 and proc.stderr == "", proc.stderr
    rows = [line.split(None, 1) for line in proc.stdout.splitlines()]
    assert [r[0] for r in rows] == shipped and all(len(r) == 2 and r[1].strip() for r in rows), proc.stdout
    code = (
        "import importlib.resources, crane_mj as cm\n"
        "sc = cm.load_scenario('realistic')\n"
        "text = importlib.resources.files('crane_mj.scenarios').joinpath('realistic.toml').read_text()\n"
        "print(sc.reference.x, sc.reference.y, sc.controller.schedule, 'profile = \"trapezoid\"' in text)\n"
    )
    proc = _run([fresh_venv / "bin" / "python", "-c", code], env=_clean_env(), cwd=tmp_path, timeout=120)
    assert proc.returncode == 0, proc.stderr
    # realistic.toml's own numbers: a 20 m by 8 m travel, scheduled over the rope
    assert proc.stdout.split() == ["20.0", "8.0", "rope", "True"], proc.stdout
    proc = _run([fresh_venv / "bin" / "crane-mj", "run", "thesis_lqr_x", "--quiet", "--set", "sim.duration=1"],
                env=_clean_env(), cwd=tmp_path, timeout=300)
    assert (proc.returncode, proc.stderr) == (0, ""), proc.stderr
    proc = _run([fresh_venv / "bin" / "crane-mj", "run", "realistc"], env=_clean_env(), cwd=tmp_path, timeout=120)
    assert proc.returncode == 2 and "shipped scenarios, by name: atlas" in proc.stderr and "realistic," in proc.stderr


def readme_python_blocks(text: str) -> list[str]:
    """The README's Python snippets that import crane_mj: fenced ```python
    blocks and indented ones."""
    blocks = [m.group(1) for m in re.finditer(r"```(?:python|py)\n(.*?)```", text, re.S)]
    blocks += [textwrap.dedent(m.group(1)) for m in re.finditer(r"(?:^|\n)\n((?:(?:    .*)?\n)+)", text)]
    return [b.strip() + "\n" for b in blocks
            if re.search(r"^(import|from) .*\bcrane_mj\b", textwrap.dedent(b).strip(), re.M)]


def test_the_readme_snippets_run_from_the_installed_wheel(fresh_venv, tmp_path):
    blocks = readme_python_blocks((ROOT / "README.md").read_text())
    assert any("load_scenario(" in b for b in blocks), "no README snippet loads a scenario"
    for block in blocks:
        proc = _run([fresh_venv / "bin" / "python", "-c", block], env=_clean_env(), cwd=tmp_path, timeout=300)
        assert proc.returncode == 0, f"README snippet failed after pip install:\n{block}\n{proc.stderr[-2000:]}"
    assert list(tmp_path.iterdir()) == [], "a README snippet left files in the working directory"
