"""The documents a newcomer reads: the README as a front door, the docs/
pages it links to, the generated scenario page and the figures' scripts."""

from __future__ import annotations

import importlib.util
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"
PAGES = sorted((ROOT / "docs").glob("*.md"))
#: The README's two commands: CI (.ci/run) and users copy them as they are.
MAIN_JOB = "python3 -m venv .venv && .venv/bin/pip install -e . && .venv/bin/crane-mj reproduce"
TESTS = 'python3 -m venv .venv && .venv/bin/pip install -e ".[test]" && .venv/bin/python -m pytest -q'


def _script(name: str):
    spec = importlib.util.spec_from_file_location(name, ROOT / "scripts" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_scenario_page_is_the_generated_one():
    page = _script("scenario_docs")
    assert (ROOT / "docs" / "scenarios.md").read_text() == page.render(), \
        "docs/scenarios.md is out of date: python scripts/scenario_docs.py"
    assert page.main(["--check"]) == 0


def test_the_scenario_page_check_fails_on_a_stale_page(tmp_path, monkeypatch):
    page = _script("scenario_docs")
    stale = tmp_path / "scenarios.md"
    stale.write_text(page.render().replace("| `crane` | `payload_mass` | kg | 16000 |", "| `crane` | `payload_mass` | kg | 15000 |"))
    monkeypatch.setattr(page, "PAGE", stale)
    monkeypatch.setattr(page, "ROOT", tmp_path)
    assert page.main(["--check"]) == 1


def test_the_readme_is_a_front_door():
    text = README.read_text()
    # Five minutes of reading: the "at most about 250 lines".
    assert len(text.splitlines()) <= 250
    blocks = [line.strip() for line in text.splitlines() if line.startswith("    ")]
    assert MAIN_JOB in blocks and TESTS in blocks
    ci = (ROOT / ".ci" / "run").read_text().strip().splitlines()[-1]
    assert ci == TESTS, "CI runs the README's test command"
    for page in ("model", "controllers", "sensing", "planning", "scenarios", "sweeps", "gym", "speed", "reliability",
                 "analysis"):
        assert f"(docs/{page}.md)" in text, page


def _slug(heading: str) -> str:
    """GitHub's anchor of a Markdown heading."""
    text = re.sub(r"[^\w\- ]", "", heading.strip().lower())
    return text.replace(" ", "-")


def _links(path: Path):
    text = re.sub(r"```.*?```", "", path.read_text(), flags=re.S)
    for target in re.findall(r"\]\(([^)\s]+)\)", text):
        if not re.match(r"[a-z]+:", target):
            yield target


@pytest.mark.parametrize("path", [README, *PAGES], ids=lambda p: p.name)
def test_every_relative_link_and_anchor_resolves(path):
    for target in _links(path):
        file, _, anchor = target.partition("#")
        dest = (path.parent / file).resolve() if file else path
        assert dest.exists(), f"{path.name}: {target} does not exist"
        if anchor:
            headings = [_slug(h) for h in re.findall(r"^#+ (.*)$", dest.read_text(), flags=re.M)]
            assert anchor in headings, f"{path.name}: no heading #{anchor} in {dest.name}"


def test_the_anchor_slug_is_githubs():
    assert _slug("One closed loop, the drive compiled into MuJoCo") == "one-closed-loop-the-drive-compiled-into-mujoco"
    assert _slug("Your own controller: the Python API") == "your-own-controller-the-python-api"


def test_every_figure_in_docs_is_made_by_its_script():
    figures = _script("docs_figures").FIGURES
    on_disk = {p.name for p in (ROOT / "docs").iterdir() if p.suffix in (".png", ".svg", ".pdf", ".gif")}
    assert on_disk == set(figures), "docs/ figures and scripts/docs_figures.py's list differ"
    shown = {}
    for page in [README, *PAGES]:
        for target in _links(page):
            name = Path(target.partition("#")[0]).name
            if name in figures:
                shown.setdefault(name, []).append(page)
    assert set(shown) == set(figures), f"figures no page shows: {set(figures) - set(shown)}"
    for name, pages in shown.items():
        for page in pages:
            if page != README:  # the README's picture is explained on the page it links
                assert "scripts/docs_figures.py" in page.read_text(), f"{page.name} shows {name} without naming its script"


@pytest.mark.slow
def test_the_readme_api_block_runs():
    text = README.read_text()
    section = text[text.index("## Python API in ten lines"):]
    block = textwrap.dedent(re.search(r"\n\n((?:    .*\n|\n)+)", section).group(1))
    assert len(block.strip().splitlines()) <= 10
    proc = subprocess.run([sys.executable, "-c", block], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    first, second = proc.stdout.strip().splitlines()
    # LQR-SMC on the realistic crane arrives within 50 mm (docs/controllers.md: 25.0 s), with some tens of kN.
    t50, peak_kn = (float(v) for v in first.split()[:2])
    assert 20 < t50 < 40 and 10 < peak_kn < 100
    metrics = eval(second, {"nan": float("nan")})
    assert metrics["time_to_50mm"] is not None and metrics["residual_sway_mm"] < 50
