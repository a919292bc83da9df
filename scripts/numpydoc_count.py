"""How many public definitions of crane_mj/ and controllers/ have numpydoc sections.

    python scripts/numpydoc_count.py [--list]

A public definition: a module-level function or class whose name does not
start with "_", in a module whose name does not either, and each public
method of such a class. It counts as documented where its docstring has a
numpydoc section (Parameters, Returns, Yields, Attributes, Raises). The
second figure also counts the definitions with nothing to document: no
parameter but self/cls and no value returned (``reset()``).
"""

from __future__ import annotations

import argparse
import ast
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SECTION = re.compile(r"^\s*(Parameters|Returns|Yields|Attributes|Raises)\s*\n\s*-{3,}", re.M)


def definitions(folder: Path):
    """(path, node) of every public definition under ``folder``."""
    for path in sorted(folder.rglob("*.py")):
        parts = path.relative_to(folder).parts
        if any(p.startswith("_") and p not in ("__init__.py", "__main__.py") for p in parts):
            continue
        for node in ast.parse(path.read_text(encoding="utf-8")).body:
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)) and not node.name.startswith("_"):
                yield path, node
                if isinstance(node, ast.ClassDef):
                    for sub in node.body:
                        if isinstance(sub, (ast.FunctionDef, ast.AsyncFunctionDef)) and not sub.name.startswith("_"):
                            yield path, sub


def nothing_to_document(node) -> bool:
    """A function of no parameter but self/cls that returns no value."""
    if isinstance(node, ast.ClassDef):
        return False
    args = [a.arg for a in node.args.posonlyargs + node.args.args + node.args.kwonlyargs]
    if [a for a in args if a not in ("self", "cls")] or node.args.vararg or node.args.kwarg:
        return False
    returns = [n for n in ast.walk(node) if isinstance(n, (ast.Return, ast.Yield, ast.YieldFrom))]
    return all(isinstance(n, ast.Return) and n.value is None for n in returns)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--list", action="store_true", help="list the definitions without sections")
    args = parser.parse_args()
    total = sections = trivial = 0
    for folder in ("crane_mj", "controllers"):
        for path, node in definitions(ROOT / folder):
            total += 1
            if SECTION.search(ast.get_docstring(node) or ""):
                sections += 1
            elif nothing_to_document(node):
                trivial += 1
            elif args.list:
                print(f"{path.relative_to(ROOT)}:{node.lineno} {node.name}")
    print(f"{sections} of {total} public definitions have numpydoc sections; "
          f"{sections + trivial} with those that have nothing to document")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
