"""Imports run with the data flow: no cycle between modules, no stage importing a later one.

Every module of the real2sim package is parsed (ast) and every import it makes is collected,
the function-local ones included (lazy imports count: they run, just later). Ranks, lowest
first; a module may import its own rank and lower ones only (docs/architecture.md):

    rank  modules
    0     config, types, errors, native,     importable by all
          transforms (pure rigid-transform math)
    1     io
    2     perception
    3     model
    4     geometry
    5     sim
    6     synth       a data generator: may use io, geometry and sim (it drops objects in MuJoCo)
    7     train       uses model and synth's data set loader
    8     pipeline, scene_report, backends   the one place that chains the stages
          export      reads a written scene folder into URDF/SDF/USD
    9     eval        builds scenes through the pipeline and scores them
          batch       builds many captures through the pipeline (on Ray)
    10    testing     the pytest plugin: compares scenes with sim.diff

real2sim never imports the CLI (real2sim_cli, the cli/ folder).
"""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "real2sim"
RANKS = {
    "config": 0, "types": 0, "errors": 0, "native": 0, "transforms": 0, "__init__": 0,
    "io": 1, "perception": 2, "model": 3, "geometry": 4, "sim": 5, "synth": 6, "train": 7,
    "pipeline": 8, "scene_report": 8, "backends": 8, "export": 8, "eval": 9, "batch": 9,
    "testing": 10,
}


def module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def imported_modules(path: Path, modules: set[str]) -> set[str]:
    """The real2sim modules `path` imports, anywhere in the file (relative imports resolved;
    `from real2sim.x import y` counts as real2sim.x.y when y is a module, else real2sim.x)."""
    name = module_name(path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[:len(package.split(".")) - node.level + 1]
                base = ".".join(anchor + ([base] if base else []))
            targets = [f"{base}.{alias.name}" if f"{base}.{alias.name}" in modules else base
                       for alias in node.names]
        else:
            continue
        found.update(t for t in targets if t.split(".")[0] in ("real2sim", "real2sim_cli", "cli"))
    found.discard(name)
    return found


def stage(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "__init__"


@pytest.fixture(scope="module")
def graph() -> dict[str, set[str]]:
    files = sorted(PACKAGE.rglob("*.py"))
    modules = {module_name(p) for p in files}
    return {module_name(p): imported_modules(p, modules) for p in files}


def test_every_stage_has_a_rank(graph):
    assert {stage(m) for m in graph} <= set(RANKS), "give new stages a rank in RANKS and docs"


def test_real2sim_never_imports_the_cli(graph):
    bad = {m: sorted(i for i in imports if i.split(".")[0] != "real2sim")
           for m, imports in graph.items()}
    assert not {m: i for m, i in bad.items() if i}


def test_no_import_from_a_lower_stage_to_a_higher_one(graph):
    upward = [f"{m} (rank {RANKS[stage(m)]}) imports {i} (rank {RANKS[stage(i)]})"
              for m, imports in graph.items() for i in sorted(imports)
              if i.startswith("real2sim") and RANKS[stage(i)] > RANKS[stage(m)]]
    assert not upward, "\n".join(upward)


def test_no_import_cycle_between_modules(graph):
    modules = {m: {i for i in imports if i in graph} for m, imports in graph.items()}
    # a package's __init__ importing its own submodules is not a cycle of the code's flow
    for m in modules:
        modules[m] = {i for i in modules[m] if not (m and i.startswith(m + ".")
                                                   and m.count(".") >= 1)}
    state: dict[str, int] = {}  # 1 on the stack, 2 done
    cycles = []

    def visit(node: str, stack: list[str]) -> None:
        state[node] = 1
        stack.append(node)
        for nxt in sorted(modules[node]):
            if state.get(nxt) == 1:
                cycles.append(" -> ".join(stack[stack.index(nxt):] + [nxt]))
            elif nxt not in state:
                visit(nxt, stack)
        stack.pop()
        state[node] = 2

    for m in sorted(modules):
        if m not in state:
            visit(m, [])
    assert not cycles, "\n".join(cycles)
