"""The package's layering, checked statically from the source (stdlib ast).

Layers, lowest first (a module may import its own layer and the layers listed
as allowed for it, nothing else from crane_mj):

  base         crane_mj.errors, crane_mj.io, crane_mj.thesis, crane_mj.labels, crane_mj.progress, crane_mj.version
  scenario     crane_mj.scenario.*
  controllers  crane_mj.controllers.*   (the repository's controllers/)
  plant        crane_mj.plant.*
  sim          crane_mj.sim.*
  analysis     crane_mj.analysis.*
  media        crane_mj.media.*
  top          crane_mj, crane_mj.cli, crane_mj.__main__, crane_mj.gym

Every import counts, wherever it is (inside functions too), except for the
cycle check, which follows only the imports that run when a module is
imported (module and class bodies, not function bodies nor
``if TYPE_CHECKING:`` blocks).
"""

from __future__ import annotations

import ast
import json
import os
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = "crane_mj"
# Source folders and the dotted package each one is installed as
# (pyproject.toml maps the top-level controllers/ to crane_mj.controllers).
SOURCES = {ROOT / "crane_mj": "crane_mj", ROOT / "controllers": "crane_mj.controllers"}

BASE = frozenset({"crane_mj.errors", "crane_mj.io", "crane_mj.thesis", "crane_mj.labels", "crane_mj.progress",
                  "crane_mj.version"})
TOP = frozenset({"crane_mj", "crane_mj.cli", "crane_mj.__main__", "crane_mj.gym"})
SUBPACKAGE_LAYERS = ("scenario", "controllers", "plant", "sim", "analysis", "media")
ALLOWED = {
    "base": {"base"},
    "scenario": {"scenario", "base"},
    "controllers": {"controllers", "scenario", "base"},
    "plant": {"plant", "scenario", "base"},
    "sim": {"sim", "plant", "controllers", "scenario", "base"},
    "media": {"media", "sim", "plant", "controllers", "scenario", "base"},
    "analysis": {"analysis", "media", "sim", "plant", "controllers", "scenario", "base"},
    "top": {"top", "analysis", "media", "sim", "plant", "controllers", "scenario", "base"},
}


def layer_of(module: str) -> str | None:
    """The layer of a crane_mj module, None for one no layer claims."""
    if module in BASE:
        return "base"
    if module in TOP:
        return "top"
    if module == "crane_mj.assets" or module.startswith("crane_mj.assets."):
        return "base"  # package data (the MJCF), no code of its own
    for name in SUBPACKAGE_LAYERS:
        pkg = f"{PACKAGE}.{name}"
        if module == pkg or module.startswith(pkg + "."):
            return name
    return None


@dataclass(frozen=True)
class Import:
    importer: str  # dotted module doing the import
    path: Path
    line: int
    target: str  # dotted module imported (resolved; a submodule where `from P import sub` names one)
    source: str  # the statement as written
    names: tuple[str, ...] = ()  # for `from X import a, b`: a, b (X = target's package when a is a module)
    from_module: str = ""  # for `from X import ...`: X resolved
    runtime: bool = True  # runs when the module is imported (module/class body, not def, not TYPE_CHECKING)

    def where(self) -> str:
        return f"{self.path.relative_to(ROOT)}:{self.line}: {self.source}"


def discover() -> dict[str, Path]:
    """Every .py file under the source folders, by dotted module name."""
    modules = {}
    for folder, dotted in SOURCES.items():
        for path in sorted(folder.rglob("*.py")):
            parts = list(path.relative_to(folder).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            modules[".".join([dotted, *parts])] = path
    return modules


MODULES = discover()


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def _walk_imports(node: ast.AST, runtime: bool = True):
    """(import node, runs-at-import-time) for every import under node."""
    for child in ast.iter_child_nodes(node):
        if isinstance(child, (ast.Import, ast.ImportFrom)):
            yield child, runtime
        elif isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
            yield from _walk_imports(child, False)
        elif isinstance(child, ast.If) and _is_type_checking(child.test):
            for stmt in child.body:
                yield from _walk_imports(ast.Module(body=[stmt], type_ignores=[]), False)
            for stmt in child.orelse:
                yield from _walk_imports(ast.Module(body=[stmt], type_ignores=[]), runtime)
        else:
            yield from _walk_imports(child, runtime)


def _resolve_from(module: str, path: Path, node: ast.ImportFrom) -> str:
    if node.level == 0:
        return node.module or ""
    package = module.split(".") if path.name == "__init__.py" else module.split(".")[:-1]
    if node.level - 1 > len(package) - 1:
        raise AssertionError(f"{path.relative_to(ROOT)}:{node.lineno}: relative import climbs above {PACKAGE}")
    base = package[: len(package) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def imports_of(module: str, path: Path) -> list[Import]:
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    lines = path.read_text(encoding="utf-8").splitlines()
    found = []
    for node, runtime in _walk_imports(tree):
        source = lines[node.lineno - 1].strip()
        if isinstance(node, ast.Import):
            for alias in node.names:
                found.append(Import(module, path, node.lineno, alias.name, source, runtime=runtime))
            continue
        origin = _resolve_from(module, path, node)
        names = tuple(alias.name for alias in node.names)
        targets = set()
        for name in names:
            sub = f"{origin}.{name}"
            targets.add(sub if sub in MODULES else origin)
        for target in sorted(targets):
            found.append(Import(module, path, node.lineno, target, source, names, origin, runtime))
    return found


IMPORTS = [imp for module, path in MODULES.items() for imp in imports_of(module, path)]


def _internal(target: str) -> bool:
    return target == PACKAGE or target.startswith(PACKAGE + ".")


def _known_module(target: str) -> str | None:
    """The scanned module a dotted import target lands in (longest prefix), None if none."""
    parts = target.split(".")
    for n in range(len(parts), 0, -1):
        candidate = ".".join(parts[:n])
        if candidate in MODULES:
            return candidate
    return None


def _fail_if(violations, title):
    """Report every violation at once (one statement can yield several Import rows: de-duplicated)."""
    violations = sorted(set(violations))
    if violations:
        pytest.fail(f"{len(violations)} {title}:\n  " + "\n  ".join(violations), pytrace=False)


def test_sources_found():
    assert "crane_mj.cli" in MODULES and "crane_mj.controllers" in MODULES and "crane_mj.scenario" in MODULES
    assert len(IMPORTS) > 50


def test_every_module_has_a_layer():
    unclassified = sorted(m for m in MODULES if layer_of(m) is None)
    assert not unclassified, f"modules no layer claims (add them to tests/test_layers.py): {unclassified}"


def test_internal_imports_resolve():
    """Every crane_mj import names a module that exists (a wrong relative
    import would otherwise slip past the layer check as 'same layer')."""
    broken = []
    for imp in IMPORTS:
        if not _internal(imp.target):
            continue
        if imp.target in MODULES:
            continue
        if imp.target == "crane_mj.assets" or imp.target.startswith("crane_mj.assets."):
            if (ROOT / "assets" / "__init__.py").is_file():
                continue
        broken.append(f"{imp.where()}  ->  {imp.target} does not exist")
    _fail_if(broken, "imports of crane_mj modules that do not exist")


def test_no_module_imports_a_higher_layer():
    violations = []
    for imp in IMPORTS:
        if not _internal(imp.target):
            continue
        mine, theirs = layer_of(imp.importer), layer_of(imp.target)
        if mine is None:
            continue  # reported by test_every_module_has_a_layer
        if theirs is None or theirs not in ALLOWED[mine]:
            violations.append(f"{imp.where()}  ->  {imp.target} ({mine} may not import {theirs or 'unclassified'})")
    _fail_if(violations, "layer violations")


def test_controllers_import_only_base_and_scenario_from_crane_mj():
    """Stated on its own: controllers may use nothing of crane_mj but base and scenario."""
    violations = [
        imp.where()
        for imp in IMPORTS
        if layer_of(imp.importer) == "controllers"
        and _internal(imp.target)
        and layer_of(imp.target) not in {"controllers", "scenario", "base"}
    ]
    _fail_if(violations, "controllers importing beyond base/scenario")


def test_controllers_never_import_mujoco():
    violations = [
        imp.where()
        for imp in IMPORTS
        if layer_of(imp.importer) == "controllers" and (imp.target == "mujoco" or imp.target.startswith("mujoco."))
    ]
    _fail_if(violations, "controllers importing mujoco")


def _private(name: str) -> bool:
    return name.startswith("_") and not name.startswith("__")


def test_no_private_names_imported_from_other_modules():
    violations = []
    for imp in IMPORTS:
        for name in imp.names:
            if not _private(name):
                continue
            # `from . import _sub` of a private submodule of the importer's own package is its business
            importer_pkg = imp.importer if MODULES[imp.importer].name == "__init__.py" else imp.importer.rpartition(".")[0]
            if f"{imp.from_module}.{name}" in MODULES and imp.from_module == importer_pkg:
                continue
            violations.append(f"{imp.where()}  ->  private {name} from {imp.from_module}")
    _fail_if(violations, "private names imported from another module")


def _import_graph() -> dict[str, set[str]]:
    graph: dict[str, set[str]] = {m: set() for m in MODULES}
    for imp in IMPORTS:
        if not imp.runtime or not _internal(imp.target):
            continue
        target = _known_module(imp.target)
        if target and target != imp.importer:
            graph[imp.importer].add(target)
    return graph


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found = []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def test_no_circular_imports():
    graph = _import_graph()
    cycles = _cycles(graph)
    report = []
    for component in cycles:
        members = set(component)
        edges = [
            imp.where()
            for imp in IMPORTS
            if imp.runtime and imp.importer in members and _known_module(imp.target) in members - {imp.importer}
        ]
        report.append(" <-> ".join(component) + "\n    " + "\n    ".join(sorted(set(edges))))
    _fail_if(report, "circular imports (import-time edges)")


def test_cycle_finder_finds_a_cycle():
    """The checker itself: a planted cycle is found, a DAG is not."""
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": set()}) == []


def _python(code: str, env: dict[str, str], cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, cwd=cwd, timeout=120)


def _env(**drop) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in drop and k != "PYTHONPATH"}
    return env


def test_scenario_layer_stays_light(tmp_path):
    code = (
        "import json, sys\n"
        "import crane_mj.scenario\n"
        "heavy = ('mujoco', 'scipy', 'control', 'matplotlib')\n"
        "print(json.dumps(sorted(m for m in sys.modules if m.split('.')[0] in heavy)))\n"
    )
    proc = _python(code, _env(), tmp_path)
    assert proc.returncode == 0, proc.stderr
    loaded = json.loads(proc.stdout.strip().splitlines()[-1])
    assert not loaded, f"import crane_mj.scenario pulled in: {loaded}"


def test_import_does_not_set_mujoco_gl(tmp_path):
    env = _env(MUJOCO_GL=True)
    assert "MUJOCO_GL" not in env
    proc = _python("import os, crane_mj; print(repr(os.environ.get('MUJOCO_GL')))", env, tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "None", f"import crane_mj set MUJOCO_GL={proc.stdout.strip()}"


@pytest.mark.parametrize(
    "importer, target, allowed",
    [
        ("crane_mj.plant.model", "crane_mj.controllers.lqr", False),
        ("crane_mj.controllers.lqr", "crane_mj.plant", False),
        ("crane_mj.controllers.lqr", "crane_mj.scenario.schema", True),
        ("crane_mj.scenario.schema", "crane_mj.plant", False),
        ("crane_mj.errors", "crane_mj.scenario", False),
        ("crane_mj.media.plots", "crane_mj.analysis.tables", False),
        ("crane_mj.analysis.reproduce", "crane_mj.media.plots", True),
        ("crane_mj.sim.design", "crane_mj.controllers", True),
        ("crane_mj.sim.run", "crane_mj.analysis", False),
        ("crane_mj.sim.run", "crane_mj.cli", False),
        ("crane_mj.cli", "crane_mj.analysis.compare", True),
    ],
)
def test_layer_rules(importer, target, allowed):
    """The rule table itself, on known cases."""
    assert (layer_of(target) in ALLOWED[layer_of(importer)]) is allowed


@pytest.mark.parametrize(
    "importer, source, expected",
    [
        ("crane_mj.sim.run", "from ..plant import Plant", "crane_mj.plant"),
        ("crane_mj.sim.run", "from .loop import run_closed_loop", "crane_mj.sim.loop"),
        ("crane_mj.sim", "from .run import run_scenario", "crane_mj.sim.run"),
        ("crane_mj.controllers.lqr", "from ..scenario import AXES", "crane_mj.scenario"),
        ("crane_mj.scenario.presets", "from .. import thesis", "crane_mj.thesis"),
        ("crane_mj.cli", "from .plant.analytic import axis_matrices", "crane_mj.plant.analytic"),
    ],
)
def test_relative_imports_resolve(importer, source, expected):
    """The resolver itself, on known cases."""
    path = MODULES[importer]
    node = ast.parse(source).body[0]
    origin = _resolve_from(importer, path, node)
    sub = f"{origin}.{node.names[0].name}"
    assert (sub if sub in MODULES else origin) == expected
