"""The package's shape, as the README's layout table states it.

Walks every import in ``host/penpuppet`` (function-level ones included), and fails on an import
cycle, on an import against the layer order the README's table gives, on a function-level import
with no comment saying why it is there (beside it, or once for a module in a line at its top that
starts ``# imports inside functions:``), and on a module over 500 lines.
"""

from __future__ import annotations

import ast
import io
import re
import tokenize
from collections import defaultdict
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "host" / "penpuppet"
README = ROOT / "README.md"
MAX_LINES = 500


def _modules() -> dict[str, Path]:
    found = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = ["penpuppet", *path.relative_to(PACKAGE).with_suffix("").parts]
        if parts[-1] == "__init__":
            parts.pop()
        found[".".join(parts)] = path
    return found


MODULES = _modules()
# compiled modules (the C cores) are leaves: imported, never importing ours
COMPILED = {
    ".".join(["penpuppet", *p.relative_to(PACKAGE).parent.parts, p.name.split(".")[0]])
    for p in PACKAGE.rglob("*.c")
    if p.name.startswith("_")
}


def _imports(name: str, path: Path) -> list[tuple[str, ast.stmt, bool]]:
    """(imported penpuppet module, the statement, whether it runs at import time of ``name``)."""
    tree = ast.parse(path.read_text(), str(path))
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    top: set[int] = set()

    def mark(body: list[ast.stmt]) -> None:  # module level, and the blocks that run with it
        for node in body:
            top.add(id(node))
            if isinstance(node, ast.If) and not _is_type_checking(node.test):
                mark(node.body)
                mark(node.orelse)
            elif isinstance(node, ast.Try):
                mark(node.body)
                for handler in node.handlers:
                    mark(handler.body)
                mark(node.orelse)
                mark(node.finalbody)

    mark(tree.body)
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module or ""
            targets = [f"{module}.{alias.name}" for alias in node.names] + [module]
        else:
            continue
        for target in targets:
            if any(target == c or target.startswith(c + ".") for c in COMPILED):
                break
            while target and target not in MODULES:
                target = target.rpartition(".")[0]
            if target and target != name:
                found.append((target, node, id(node) in top))
                break
    return found


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def _layer_rules() -> dict[str, set[str]]:
    """unit -> the units it may import, read from the README's layout table."""
    rules: dict[str, set[str]] = {}
    for line in README.read_text().splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) != 3 or not cells[0].startswith("`host/penpuppet/"):
            continue
        may = set(re.findall(r"`(\w+)`", cells[1]))
        for unit in re.findall(r"`host/penpuppet/(\w+)(?:/|\.py)`", cells[0]):
            rules[unit] = may
    return rules


def _unit(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "penpuppet"


def test_readme_table_names_every_part_of_the_package() -> None:
    rules = _layer_rules()
    units = {_unit(m) for m in MODULES} - {"penpuppet", "__main__"}
    assert units - rules.keys() == set(), "parts of host/penpuppet missing from README's layout"
    assert rules.keys() - units == set(), "README's layout names parts that do not exist"
    for unit, may in rules.items():
        assert may <= rules.keys(), f"{unit} may import unknown parts {may - rules.keys()}"


def test_imports_follow_the_layer_order() -> None:
    rules = _layer_rules()
    wrong = []
    for name, path in MODULES.items():
        here = _unit(name)
        for target, node, _ in _imports(name, path):
            there = _unit(target)
            if here == "penpuppet":
                wrong.append(f"{path.name}:{node.lineno}: penpuppet/__init__ imports {target}")
            elif here == "__main__" or there in (here, "penpuppet"):
                continue
            elif there not in rules.get(here, set()):
                rel = path.relative_to(PACKAGE)
                wrong.append(f"{rel}:{node.lineno}: {here} may not import {there} ({target})")
    assert wrong == []


def test_no_import_cycle() -> None:
    graph: dict[str, set[str]] = defaultdict(set)
    for name, path in MODULES.items():
        for target, _, _ in _imports(name, path):
            graph[name].add(target)
    cycles = _cycles(graph)
    assert cycles == [], "import cycles: " + "; ".join(" -> ".join(c) for c in cycles)


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            scc = []
            while True:
                w = stack.pop()
                on.discard(w)
                scc.append(w)
                if w == v:
                    break
            if len(scc) > 1:
                found.append(sorted(scc))

    for v in sorted(MODULES):
        if v not in index:
            visit(v)
    return found


def _comment_lines(path: Path) -> set[int]:
    tokens = tokenize.generate_tokens(io.StringIO(path.read_text()).readline)
    return {t.start[0] for t in tokens if t.type == tokenize.COMMENT}


DEFERRED = "# imports inside functions:"  # a module's one line for all of them (the CLI's)


@pytest.mark.parametrize("name", sorted(MODULES))
def test_function_level_imports_say_why(name: str) -> None:
    path = MODULES[name]
    if any(line.startswith(DEFERRED) for line in path.read_text().splitlines()):
        return  # the module says why once, at its top
    comments = _comment_lines(path)
    tree = ast.parse(path.read_text())
    nested = []
    for func in ast.walk(tree):
        if not isinstance(func, (ast.FunctionDef, ast.AsyncFunctionDef)):
            continue
        body_imports = [n for n in ast.walk(func) if isinstance(n, (ast.Import, ast.ImportFrom))]
        for node in body_imports:
            # one comment covers a run of imports: on the line, or in the lines just above
            start = node.lineno
            while start - 1 in {n.lineno for n in body_imports}:
                start -= 1
            if not ({start - 2, start - 1} | set(range(start, node.end_lineno + 1))) & comments:
                nested.append(f"{path.relative_to(PACKAGE)}:{node.lineno}")
    assert nested == [], "function-level imports without a comment saying why"


@pytest.mark.parametrize("name", sorted(MODULES))
def test_module_is_at_most_500_lines(name: str) -> None:
    lines = MODULES[name].read_text().count("\n")
    assert lines <= MAX_LINES, f"{MODULES[name].relative_to(PACKAGE)} has {lines} lines"
