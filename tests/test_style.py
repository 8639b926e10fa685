"""The house rules: ruff and mypy pass, and the imports run one way.

app/cli -> app/commands, app/bench -> app/server, app/recording -> app/viewer -> app/live
-> app/experiments -> app/scenario -> dynamics, surfaces. Only the viewer and the server import
viser; no floor imports one above it; no module imports another's private name; no circles.
"""

from __future__ import annotations

import ast
import re
import shutil
import subprocess
import sys
from functools import cache
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("app", "dynamics", "surfaces")
LAZY = {"viser", "matplotlib", "playwright", "PIL", "imageio_ffmpeg", "dask", "numba", "mujoco"}
"""What may be imported inside a function: heavy or optional, at the program's edge."""


def tool(name: str, *args: str) -> subprocess.CompletedProcess:
    exe = shutil.which(name)
    cmd = [exe, *args] if exe else [sys.executable, "-m", name, *args]
    return subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=600)


def test_ruff_check():
    out = tool("ruff", "check", ".")
    assert out.returncode == 0, out.stdout + out.stderr


def test_ruff_format():
    out = tool("ruff", "format", "--check", ".")
    assert out.returncode == 0, out.stdout + out.stderr


def test_mypy_finds_no_errors():
    out = tool("mypy", *PACKAGES)
    assert out.returncode == 0, out.stdout[-5000:] + out.stderr


def test_the_package_ships_py_typed():
    assert (ROOT / "app" / "py.typed").exists()
    assert "py.typed" in (ROOT / "pyproject.toml").read_text()


def modules() -> dict[str, Path]:
    """Every module of the three packages by its dotted name."""
    out = {}
    for package in PACKAGES:
        for path in (ROOT / package).rglob("*.py"):
            parts = path.relative_to(ROOT).with_suffix("").parts
            name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
            out[name] = path
    return out


@cache
def tree(path: Path) -> ast.Module:
    return ast.parse(path.read_text())


def imports(path: Path, *, top_level_only: bool = False) -> list[tuple[str, list[str], bool]]:
    """(module, names imported from it, inside a function?) of each import in ``path``."""
    found = []
    functions = [n for n in ast.walk(tree(path)) if isinstance(n, ast.FunctionDef)]
    nested = {id(n) for f in functions for n in ast.walk(f) if n is not f}
    for node in ast.walk(tree(path)):
        inner = id(node) in nested
        if top_level_only and inner:
            continue
        if isinstance(node, ast.Import):
            found += [(a.name, [], inner) for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.append((node.module, [a.name for a in node.names], inner))
    return found


def imported_packages(package: str) -> set[str]:
    return {
        m.split(".")[0]
        for name, p in modules().items()
        if name.startswith(package)
        for m, _, _ in imports(p)
    }


@pytest.mark.parametrize(
    "package, forbidden",
    [("surfaces", {"dynamics", "app", "viser"}), ("dynamics", {"app", "viser", "surfaces"})],
)
def test_layering(package, forbidden):
    assert not imported_packages(package) & forbidden


def test_only_the_viewer_and_the_server_import_viser():
    offenders = [
        name
        for name, p in modules().items()
        if any(m.split(".")[0] == "viser" for m, _, _ in imports(p))
        and not (name.startswith("app.viewer") or name == "app.server")
    ]
    assert offenders == []


TOP = ("app.cli", "app.commands", "app.study_command", "app.bench", "app.server", "app.recording")
FLOORS = {
    "app.viewer": TOP,
    "app.live": (*TOP, "app.viewer"),
    "app.experiments": (*TOP, "app.viewer", "app.live"),
    "app.scenario": (*TOP, "app.viewer", "app.live", "app.experiments"),
}
"""Each floor of the app and the floors above it, which it never imports."""


@pytest.mark.parametrize("floor", FLOORS)
def test_no_floor_imports_one_above_it(floor):
    offenders = [
        (name, m)
        for name, p in modules().items()
        if name == floor or name.startswith(floor + ".")
        for m, _, _ in imports(p)
        if any(m == above or m.startswith(above + ".") for above in FLOORS[floor])
    ]
    assert offenders == []


def test_no_import_circles():
    mods = modules()
    # ``from pkg import mod`` is an edge to pkg.mod; ``from mod import name`` one to mod
    graph = {
        name: {
            target
            for m, names, _ in imports(p, top_level_only=True)
            for target in ([f"{m}.{n}" for n in names if f"{m}.{n}" in mods] or [m])
            if target in mods and target != name
        }
        for name, p in mods.items()
    }
    state: dict[str, int] = {}
    cycle: list[str] = []

    def visit(node: str, path: list[str]) -> bool:
        state[node] = 1
        for nxt in sorted(graph[node]):
            if state.get(nxt) == 1:
                cycle.extend([*path[path.index(nxt) :], nxt] if nxt in path else [node, nxt])
                return True
            if nxt not in state and visit(nxt, [*path, nxt]):
                return True
        state[node] = 2
        return False

    for name in sorted(graph):
        if name not in state and visit(name, [name]):
            break
    assert cycle == [], " -> ".join(cycle)


def test_no_module_imports_another_modules_private_name():
    offenders = [
        (name, m, n)
        for name, p in modules().items()
        for m, names, _ in imports(p)
        for n in names
        if n.startswith("_") and m != "__future__"
    ]
    assert offenders == []


def test_only_heavy_edges_are_imported_inside_functions():
    offenders = [
        (name, m)
        for name, p in modules().items()
        for m, _, inner in imports(p)
        if inner and m.split(".")[0] not in LAZY
    ]
    assert offenders == []


def test_fmt_skip_only_where_a_table_reads_better():
    count = sum(
        len(re.findall(r"# fmt: skip", p.read_text()))
        for package in (*PACKAGES, "tests")
        for p in (ROOT / package).rglob("*.py")
    )
    assert count <= 10


def test_no_file_is_long_unless_it_says_why():
    long = []
    for package in PACKAGES:
        for p in (ROOT / package).rglob("*.py"):
            lines = p.read_text().count("\n")
            doc = ast.get_docstring(tree(p)) or ""
            if lines > 600 or (lines > 400 and "long because" not in doc):
                long.append((str(p.relative_to(ROOT)), lines))
    assert long == []  # none over 600 lines; over 400, the module says why
