"""The house's architecture rules, checked on the source: import direction by role, no import cycle
(every import counts, also those under TYPE_CHECKING and inside functions), no module over 600 lines."""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = ("usv_common", "onboard", "planner", "groundstation", "usv_cli", "simulation", "analysis", "sitl",
            "sim_vehicle")
MAX_LINES = 600

# what each role may import, besides the standard library and third-party packages (see each package's docstring)
ALLOWED: dict[str, set[str]] = {
    "usv_common": set(),
    "onboard": {"usv_common"},
    "planner": {"usv_common"},
    # flight-critical ground station: never the simulator, analysis, the launcher or the CLI.  The scenario file's
    # hull section is the simulator's HullParams (sim_vehicle.hull), the one exception, named below.
    "groundstation": {"usv_common", "onboard", "planner"},
    "sim_vehicle": {"usv_common"},
    "simulation": {"usv_common", "onboard", "planner", "groundstation", "sim_vehicle"},
    "analysis": {"usv_common", "onboard", "planner", "groundstation", "simulation"},
    "usv_cli": {"usv_common", "onboard", "planner", "groundstation", "simulation", "analysis", "sim_vehicle"},
    "sitl": {"usv_common", "groundstation", "analysis", "usv_cli", "simulation"},
}
EXCEPTIONS = {("groundstation.scenario", "sim_vehicle.hull")}


def modules() -> dict[str, Path]:
    out: dict[str, Path] = {}
    for pkg in PACKAGES:
        for p in sorted((ROOT / pkg).rglob("*.py")):
            rel = p.relative_to(ROOT).with_suffix("")
            parts = rel.parts[:-1] if rel.name == "__init__" else rel.parts
            out[".".join(parts)] = p
    return out


def imports_of(path: Path, name: str, known: set[str]) -> set[str]:
    tree = ast.parse(path.read_text(), str(path))
    found: set[str] = set()
    pkg = name if path.name == "__init__.py" else name.rpartition(".")[0]
    for node in ast.walk(tree):
        targets: list[str] = []
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                up = pkg.split(".")
                base = ".".join(up[: len(up) - node.level + 1] + ([base] if base else []))
            targets = [base] + [f"{base}.{a.name}" for a in node.names]
        for t in targets:
            # the longest known module the import names
            while t and t not in known:
                t = t.rpartition(".")[0]
            if t and t != name:
                found.add(t)
    return found


MODS = modules()
GRAPH = {m: imports_of(p, m, set(MODS)) for m, p in MODS.items()}


def test_roles_import_only_what_their_docstring_allows() -> None:
    bad = []
    for m, deps in GRAPH.items():
        role = m.split(".")[0]
        for d in deps:
            other = d.split(".")[0]
            if other != role and other not in ALLOWED[role] and (m, d) not in EXCEPTIONS:
                bad.append(f"{m} imports {d}")
    assert not bad, "\n".join(sorted(bad))


def test_flight_ground_station_never_imports_simulator_analysis_launcher_or_cli() -> None:
    forbidden = ("simulation", "analysis", "sitl", "usv_cli")
    seen: set[str] = set()
    todo = [m for m in GRAPH if m.startswith("groundstation")]
    while todo:                                        # transitively: what the flight code pulls in
        m = todo.pop()
        if m in seen:
            continue
        seen.add(m)
        todo.extend(GRAPH[m])
    assert not sorted(m for m in seen if m.split(".")[0] in forbidden)


def test_no_import_cycle() -> None:
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    cycles: list[list[str]] = []

    def visit(v: str) -> None:                         # Tarjan's strongly connected components
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(GRAPH[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                cycles.append(sorted(comp))

    for v in sorted(GRAPH):
        if v not in index:
            visit(v)
    assert not cycles, cycles


@pytest.mark.parametrize("name", sorted(MODS))
def test_module_at_most_600_lines(name: str) -> None:
    n = len(MODS[name].read_text().splitlines())
    assert n <= MAX_LINES, f"{MODS[name].relative_to(ROOT)} has {n} lines"


def test_every_package_says_what_it_may_import() -> None:
    for pkg in PACKAGES:
        doc = ast.get_docstring(ast.parse((ROOT / pkg / "__init__.py").read_text()))
        assert doc and "import" in doc, f"{pkg}/__init__.py needs a docstring saying what it may import"
