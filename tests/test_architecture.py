"""The package's shape: no import circle (lazy imports included), and no module reaching into
another module's underscore names."""

from __future__ import annotations

import ast
from pathlib import Path

import lasertwin

ROOT = Path(lasertwin.__file__).resolve().parent
PACKAGE = "lasertwin"


def _modules() -> dict[str, Path]:
    out = {}
    for path in sorted(ROOT.rglob("*.py")):
        rel = path.relative_to(ROOT).with_suffix("")
        parts = [PACKAGE, *rel.parts]
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


MODULES = _modules()


def _is_package(name: str) -> bool:
    return MODULES[name].name == "__init__.py"


def _resolve(current: str, level: int, module: str | None) -> str:
    if level == 0:
        return module or ""
    base = current.split(".") if _is_package(current) else current.split(".")[:-1]
    base = base[: len(base) - (level - 1)] if level > 1 else base
    return ".".join(base + ([module] if module else []))


def _imports(name: str) -> list[tuple[str, list[str], int]]:
    """(imported module, names taken from it, line) for every import in the module, at any depth."""
    tree = ast.parse(MODULES[name].read_text(encoding="utf-8"))
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.startswith(PACKAGE):
                    found.append((alias.name, [], node.lineno))
        elif isinstance(node, ast.ImportFrom):
            target = _resolve(name, node.level, node.module)
            if target.split(".")[0] != PACKAGE:
                continue
            names = [a.name for a in node.names]
            # `from . import x` imports the module x when x is one
            subs = [n for n in names if f"{target}.{n}" in MODULES]
            for n in subs:
                found.append((f"{target}.{n}", [], node.lineno))
            rest = [n for n in names if n not in subs]
            if rest or not subs:
                found.append((target, rest, node.lineno))
    return found


def _graph() -> dict[str, set[str]]:
    graph: dict[str, set[str]] = {m: set() for m in MODULES}
    for m in MODULES:
        for target, _, _ in _imports(m):
            if target in MODULES and target != m:
                # a package's own __init__ re-exporting its submodules is not a circle
                if target != m.rsplit(".", 1)[0] or not m.startswith(target + "."):
                    graph[m].add(target)
    return graph


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []
    counter = [0]

    def visit(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(graph[v]):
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
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_the_cycle_finder_finds_a_cycle():
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert _cycles({"a": {"b"}, "b": set()}) == []


def test_no_import_circle_even_through_lazy_imports():
    assert _cycles(_graph()) == []


def _private_uses(name: str) -> list[str]:
    """Underscore names of *other* lasertwin modules that ``name`` uses: imported by name, or
    read as an attribute of an imported lasertwin module or of a name imported from one."""
    tree = ast.parse(MODULES[name].read_text(encoding="utf-8"))
    bad = []
    imported: dict[str, str] = {}  # local name -> module it came from
    for target, names, line in _imports(name):
        if target == name:
            continue
        for n in names:
            if n.startswith("_") and not n.startswith("__"):
                bad.append(f"{name}:{line} imports {target}.{n}")
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            target = _resolve(name, node.level, node.module)
            if target.split(".")[0] == PACKAGE and target != name:
                for a in node.names:
                    imported[a.asname or a.name] = target
        elif isinstance(node, ast.Import):
            for a in node.names:
                if a.name.startswith(PACKAGE):
                    imported[(a.asname or a.name).split(".")[0]] = a.name
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and node.attr.startswith("_") and not node.attr.startswith("__"):
            base = node.value
            if isinstance(base, ast.Name) and base.id in imported:
                bad.append(f"{name}:{node.lineno} uses {base.id}.{node.attr} (from {imported[base.id]})")
    return bad


def test_the_private_name_finder_sees_a_reach_across_modules(tmp_path, monkeypatch):
    fake = {"lasertwin.a": tmp_path / "a.py", "lasertwin.b": tmp_path / "b.py"}
    fake["lasertwin.a"].write_text("from .b import _hidden, shown\nfrom . import b\nx = b._inner\ny = shown._z\n")
    fake["lasertwin.b"].write_text("_hidden = 1\n")
    monkeypatch.setattr(__import__(__name__), "MODULES", fake, raising=False)
    global MODULES
    saved, MODULES = MODULES, fake
    try:
        found = _private_uses("lasertwin.a")
    finally:
        MODULES = saved
    assert len(found) == 3, found


def test_no_module_uses_another_modules_underscore_names():
    bad = [b for m in MODULES for b in _private_uses(m)]
    assert bad == []
