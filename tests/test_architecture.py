"""The flow geometry -> rcs_solver -> validation -> reports is one-way (docs/architecture.md):
no module imports a stage to its right. Checked on the source (every import statement,
lazy ones inside functions included)."""

from __future__ import annotations

import ast

import pytest

from tests.conftest import ROOT

STAGES = ("geometry", "rcs_solver", "validation", "reports")


def imported_stages(path) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
    return {n.split(".")[0] for n in names} & set(STAGES)


@pytest.mark.parametrize("stage", STAGES)
def test_no_stage_imports_a_later_one(stage):
    later = set(STAGES[STAGES.index(stage) + 1:])
    offenders = {str(p.relative_to(ROOT)): sorted(imported_stages(p) & later)
                 for p in (ROOT / stage).rglob("*.py") if imported_stages(p) & later}
    assert not offenders, f"backward imports: {offenders}"


# -- no import circles inside validation/ (issue 20) --------------------------------------------

def module_graph(package: str = "validation") -> dict[str, set[str]]:
    """Module → the modules of ``package`` it imports, at module level or inside functions.

    ``import a.b.c`` and ``from a.b import c`` (c a module) point at ``a.b.c``; ``from a.b
    import name`` at ``a.b``. The packages a module's import initialises on the way (``a``,
    ``a.b``) are not edges: a package's ``__init__`` that imports its own modules is not a
    circle with them. ``if TYPE_CHECKING:`` imports count too (conservative)."""
    files = {}
    for p in (ROOT / package).rglob("*.py"):
        parts = list(p.relative_to(ROOT).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        files[".".join(parts)] = p

    def resolve(name: str) -> str | None:
        while name and name not in files:
            name = name.rpartition(".")[0]
        return name or None

    graph: dict[str, set[str]] = {m: set() for m in files}
    for mod, path in files.items():
        here = mod.split(".") if path.name == "__init__.py" else mod.split(".")[:-1]
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            targets = []
            if isinstance(node, ast.Import):
                targets = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    base = ".".join(here[:len(here) - node.level + 1] + ([base] if base else []))
                targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in files else base
                           for a in node.names]
            for name in targets:
                target = resolve(name) if name.split(".")[0] == package else None
                if target and target != mod:
                    graph[mod].add(target)
    return graph


def import_circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    circles = []

    def visit(v: str) -> None:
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
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                circles.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return circles


def test_the_circle_finder_finds_a_circle():
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    assert import_circles(graph) == [["a", "b", "c"]]
    assert import_circles({"a": {"b"}, "b": set()}) == []


def test_no_import_circle_among_validations_modules():
    graph = module_graph("validation")
    assert "validation.compute.engine" in graph and graph["validation.montecarlo.campaign"]
    circles = import_circles(graph)
    detail = [{m: sorted(graph[m] & set(c)) for m in c} for c in circles]
    assert not circles, f"import circles (module-level and function-level imports): {detail}"


def test_checks_imports_no_suite():
    """The record and the decorator know no suite; the lookup is validation.suites.registry."""
    imported = module_graph("validation")["validation.checks"]
    assert not {m for m in imported if m.startswith("validation.suites")}, imported


def test_the_engine_layer_imports_no_campaign_driveby_suite_or_report():
    graph = module_graph("validation")
    above = ("validation.montecarlo", "validation.driveby", "validation.suites",
             "validation.estimators")
    offenders = {m: sorted(t for t in ts if t.startswith(above))
                 for m, ts in graph.items() if m.startswith("validation.compute")}
    assert not any(offenders.values()), offenders
    for p in (ROOT / "validation" / "compute").rglob("*.py"):
        assert "reports" not in imported_stages(p), p


def test_seeding_per_chunk_is_the_documented_stream():
    """validation.compute.seeds.stream is the campaigns' stream of before, bit for bit:
    realization i of seed s is ``default_rng(SeedSequence(s, spawn_key=(i,)))``."""
    import numpy as np

    from validation.compute.seeds import stream
    from validation.montecarlo.campaign import realization_stream

    for seed, i in ((0, 0), (5, 383), (2**40, 7)):
        want = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(i,))).random(9)
        assert np.array_equal(stream(seed, i).random(9), want)
        assert np.array_equal(realization_stream(seed, i).random(9), want)
