"""The layers stay as drawn: the import-linter contract (cli → report/api → studies →
experiments → store → schema → core, pyproject.toml), no import cycle between the
package's modules, and no cycle between the Rust core's modules either."""

import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """A cycle of the directed graph, or None (depth-first search with colours)."""
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(n: str) -> list[str] | None:
        state[n] = 1
        stack.append(n)
        for m in sorted(graph.get(n, ())):
            if state.get(m) == 1:
                return [*stack[stack.index(m) :], m]
            if m not in state and (found := visit(m)):
                return found
        stack.pop()
        state[n] = 2
        return None

    for n in sorted(graph):
        if n not in state and (found := visit(n)):
            return found
    return None


def test_cycle_finder_finds_a_cycle():
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": set()}) is None


def test_the_layer_contract_holds():
    exe = shutil.which("lint-imports") or str(Path(sys.executable).with_name("lint-imports"))
    r = subprocess.run([exe], cwd=ROOT, capture_output=True, text=True)
    assert r.returncode == 0 and "1 kept, 0 broken" in r.stdout, r.stdout + r.stderr


def test_no_import_cycle_between_python_modules():
    grimp = pytest.importorskip("grimp")
    g = grimp.build_graph("regendamp")
    graph = {m: set(g.find_modules_directly_imported_by(m)) for m in g.modules}
    # A package imports its own modules in its __init__; that is not a cycle of concerns.
    graph = {m: {d for d in deps if not d.startswith(m + ".")} for m, deps in graph.items()}
    assert _cycle(graph) is None


def test_no_module_cycle_in_the_rust_core():
    src = ROOT / "crates" / "regen-core" / "src"
    top = {p.stem if p.is_file() else p.name for p in src.iterdir() if p.name not in ("lib.rs",)}
    graph: dict[str, set[str]] = {m: set() for m in top}
    for path in src.rglob("*.rs"):
        rel = path.relative_to(src)
        module = rel.parts[0].removesuffix(".rs")
        if module == "lib" or "tests" in rel.parts or rel.name == "tests.rs":
            continue
        text = re.sub(r"#\[cfg\(test\)\]\s*mod tests \{.*", "", path.read_text(), flags=re.S)
        for used in re.findall(r"crate::([a-z_]+)", text):
            if used in top and used != module:
                graph[module].add(used)
    assert _cycle(graph) is None, _cycle(graph)


def test_the_command_modules_do_not_import_each_other():
    """The study commands take the shared app and options from `cli.common`, not from the
    package that registers them (which imports them)."""
    grimp = pytest.importorskip("grimp")
    g = grimp.build_graph("regendamp")
    assert "regendamp.cli" not in g.find_modules_directly_imported_by("regendamp.cli.studies")
    assert "regendamp.cli.common" in g.find_modules_directly_imported_by("regendamp.cli.studies")
    assert not {"regendamp.cli", "regendamp.cli.studies"} & set(
        g.find_modules_directly_imported_by("regendamp.cli.common")
    )


def _code_lines(path: Path) -> int:
    """Lines of code: not blank, not a comment, not inside a docstring."""
    import ast

    src = path.read_text()
    docs: set[int] = set()
    for node in ast.walk(ast.parse(src)):
        body = getattr(node, "body", None)
        if isinstance(body, list) and body and isinstance(body[0], ast.Expr):
            first = body[0].value
            if isinstance(first, ast.Constant) and isinstance(first.value, str):
                docs |= set(range(body[0].lineno, (body[0].end_lineno or body[0].lineno) + 1))
    return sum(
        1
        for i, line in enumerate(src.splitlines(), 1)
        if line.strip() and not line.strip().startswith("#") and i not in docs
    )


def test_no_python_module_outgrows_one_concern():
    """A module over ~550 lines of code holds more than one concern (store.py held the
    folder, its commits and the cache at 654)."""
    sizes = {p.relative_to(ROOT).as_posix(): _code_lines(p) for p in (ROOT / "python" / "regendamp").rglob("*.py")}
    big = {p: n for p, n in sizes.items() if n > 550}
    assert not big, big
