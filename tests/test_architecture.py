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


# ---------------------------------------------------------------------------------------- layers
#: The package's layers, lowest first.  A module may import its own layer and the layers below
#: it, never one above: physics and the bench never import tasks, control, the loop or the
#: front-ends; tasks never import control (a task says what its controller must provide: the
#: contract is the task's, control implements it, and control may use the tasks' public types:
#: the profile, the region, the measurements); tasks and control never import the loop or the
#: front-ends.  ``lasertwin.exceptions`` is below everything (common may import it and nothing
#: else of the package); the package itself (its lazy public face) and ``__main__`` are above
#: everything, except that any module may read ``lasertwin.__version__``.
LAYERS = ("exceptions", "common", "physics", "bench", "tasks", "control", "loop", "apps", "")
_TOP = len(LAYERS) - 1

#: Known reaches against the layers, (module, imported module): none.  A planted case below shows
#: that an entry here suppresses exactly its own reach.
KNOWN_LAYER_EXCEPTIONS: set[tuple[str, str]] = set()

#: Inside the front-ends (lasertwin.apps.<front-end>), one front-end does not reach into another;
#: what several share lives in modules any of them may use: one trial of each task (trial,
#: region.trial), the unknowns' table, the specimen plan, the recorder (viz) and the batch engine
#: that runs many trials on a backend (sweep: its backends and table, used by sensitivity and
#: calibrate).  The command line and the benchmarks (perf) drive every front-end.
APPS_SHARED = ("trial", "region.trial", "unknowns", "specimens", "viz", "sweep")
APPS_DRIVERS = ("cli", "perf")


def _layer(module: str) -> int:
    parts = module.split(".")
    if len(parts) == 1 or parts[1] not in LAYERS:
        return _TOP
    return LAYERS.index(parts[1])


def _layer_violations(known: set[tuple[str, str]] = frozenset()) -> list[str]:
    bad = []
    for m in MODULES:
        here = _layer(m)
        for target, names, line in _imports(m):
            if target == PACKAGE and set(names) <= {"__version__"}:
                continue
            there = _layer(target)
            if there > here and (m, target) not in known:
                bad.append(f"{m}:{line} imports {target} ({LAYERS[there] or 'the package'} is above {LAYERS[here] or 'the package'})")
    return bad


def _front_end(module: str) -> str | None:
    """The front-end a module of lasertwin.apps belongs to (None: a shared module, a driver, or
    not a front-end at all)."""
    prefix = PACKAGE + ".apps."
    if not module.startswith(prefix):
        return None
    rest = module[len(prefix):]
    for shared in APPS_SHARED + APPS_DRIVERS:
        if rest == shared or rest.startswith(shared + "."):
            return None
    return rest.split(".")[0]


def _front_end_reaches() -> list[str]:
    bad = []
    for m in MODULES:
        mine = _front_end(m)
        if mine is None:
            continue
        for target, _, line in _imports(m):
            theirs = _front_end(target)
            if theirs is not None and theirs != mine:
                bad.append(f"{m}:{line} imports {target} (front-end {theirs!r} from {mine!r})")
    return bad


def _with_modules(fake: dict[str, Path], finder, *args):
    global MODULES
    saved, MODULES = MODULES, fake
    try:
        return finder(*args)
    finally:
        MODULES = saved


def test_the_layer_check_finds_a_reach_upwards(tmp_path):
    files = {
        "lasertwin/__init__.py": "",
        "lasertwin/exceptions.py": "",
        "lasertwin/common/__init__.py": "",
        "lasertwin/common/c.py": "from lasertwin.exceptions import ParameterError\nfrom lasertwin.physics import p\n",
        "lasertwin/physics/__init__.py": "",
        "lasertwin/physics/p.py": "from lasertwin import __version__\n\ndef f():\n    from lasertwin.apps import study\n",
        "lasertwin/bench/__init__.py": "",
        "lasertwin/bench/b.py": "from ..physics import p\nfrom ..tasks.t import T\nimport lasertwin.loop.l\n",
        "lasertwin/tasks/__init__.py": "",
        "lasertwin/tasks/t.py": "from lasertwin.control.k import K\n",
        "lasertwin/control/__init__.py": "",
        "lasertwin/control/k.py": "from lasertwin.tasks.t import T\nfrom lasertwin import Profile\n",
        "lasertwin/loop/__init__.py": "",
        "lasertwin/loop/l.py": "from lasertwin.control.k import K\nfrom lasertwin.tasks.t import T\n",
        "lasertwin/apps/__init__.py": "",
        "lasertwin/apps/study.py": "from lasertwin.loop.l import run\nfrom .trial import x\n",
        "lasertwin/apps/trial.py": "",
        "lasertwin/apps/envs/__init__.py": "",
        "lasertwin/apps/envs/spot.py": "from lasertwin.apps.study import plan\nfrom ..trial import x\nfrom ..viz import v\n",
        "lasertwin/apps/viz/__init__.py": "v = 1\n",
        "lasertwin/apps/cli.py": "from .study import s\nfrom .envs import spot\n",
    }
    fake = {}
    for rel, text in files.items():
        path = tmp_path / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
        name = rel[: -len(".py")].replace("/", ".").removesuffix(".__init__")
        fake[name] = path
    found = _with_modules(fake, _layer_violations)
    assert [f.split(" (")[0] for f in found] == [
        "lasertwin.common.c:2 imports lasertwin.physics.p",
        "lasertwin.physics.p:4 imports lasertwin.apps.study",  # a lazy import counts
        "lasertwin.bench.b:2 imports lasertwin.tasks.t",
        "lasertwin.bench.b:3 imports lasertwin.loop.l",
        "lasertwin.tasks.t:1 imports lasertwin.control.k",
        "lasertwin.control.k:2 imports lasertwin",  # the package's face is above every layer
    ], found
    known = {("lasertwin.bench.b", "lasertwin.tasks.t")}
    assert len(_with_modules(fake, _layer_violations, known)) == len(found) - 1
    assert _with_modules(fake, _front_end_reaches) == [
        "lasertwin.apps.envs.spot:1 imports lasertwin.apps.study (front-end 'study' from 'envs')"]


def test_no_module_imports_a_layer_above_its_own():
    assert _layer_violations(KNOWN_LAYER_EXCEPTIONS) == []


def test_no_front_end_reaches_into_another():
    assert _front_end_reaches() == []


# ------------------------------------------------------------------------------ module size
#: Longest module, in lines: a module holds one concept.
MAX_MODULE_LINES = 450
#: Modules over the limit: none.
KNOWN_LONG_MODULES: set[str] = set()


def test_no_module_is_longer_than_the_limit():
    long = {m: n for m, p in MODULES.items() if (n := len(p.read_text(encoding="utf-8").splitlines())) > MAX_MODULE_LINES}
    assert set(long) <= KNOWN_LONG_MODULES, long


# ---------------------------------------------------------------------------- public face
def test_every_public_name_resolves_and_star_import_works():
    import importlib

    for name in lasertwin.__all__:
        assert getattr(lasertwin, name) is not None, name
        if name != "__version__":
            module = importlib.import_module(lasertwin._PUBLIC[name])
            assert getattr(module, name) is getattr(lasertwin, name), name
            assert name in getattr(module, "__all__", [name]), f"{name} is not public in {module.__name__}"
    scope: dict = {}
    exec("from lasertwin import *", scope)
    assert set(lasertwin.__all__) <= set(scope)
