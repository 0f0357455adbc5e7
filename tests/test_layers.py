"""The package's import graph has no cycle, function-local imports included, and no module reaches
into a Simulation's private members: each module can be read, tested and replaced from below."""
from __future__ import annotations

import ast
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = (("framework", "rheosim"), ("plugins", "rheosim.plugins"))


def modules() -> dict[str, Path]:
    """Dotted module name -> file, for every module of the installed package's two source trees."""
    out = {}
    for folder, package in PACKAGES:
        for path in (ROOT / folder).rglob("*.py"):
            parts = [package, *path.relative_to(ROOT / folder).with_suffix("").parts]
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join(parts)] = path
    return out


def imports_of(name: str, path: Path, known: dict) -> set[str]:
    """The package's modules ``name`` imports anywhere in its text (top level or inside functions)."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
                base = base[:len(base) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            for alias in node.names:  # ``from . import x`` imports the module x
                sub = f"{target}.{alias.name}"
                found.add(sub if sub in known else target)
    return {m for m in found if m in known and m != name}


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on, out, counter = {}, {}, [], set(), [], [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in graph[v]:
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

    for v in graph:
        if v not in index:
            visit(v)
    return out


def test_cycle_finder_sees_a_cycle():
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert cycles({"a": {"b"}, "b": set()}) == []


def test_no_import_cycle_in_the_package():
    known = modules()
    assert "rheosim.runtime.simulation" in known and "rheosim.plugins.integrators.heun" in known
    graph = {name: imports_of(name, path, known) for name, path in known.items()}
    assert "rheosim.runtime.simulation" in graph["rheosim.runtime.calibration"]  # the finder reads the imports
    assert cycles(graph) == []


def test_no_module_uses_a_simulations_private_members():
    rx = re.compile(r"\bsim\._[a-z]\w*")
    found = []
    for name, path in modules().items():
        if name == "rheosim.runtime.simulation":
            continue
        found += [f"{path.relative_to(ROOT)}: {m}" for m in rx.findall(path.read_text())]
    assert found == []


def layer_of(name: str) -> str:
    """A module's layer: the folder under rheosim it lives in ("plugins", or "top" for the package's
    own __init__, __main__ and layout)."""
    from rheosim.layout import LAYERS

    parts = name.split(".")
    if len(parts) > 1 and parts[1] in {"plugins", *(folder for folder, _ in LAYERS)}:
        return parts[1]
    return "top"


def upward_imports(known: dict) -> list[str]:
    """Every import of a module from a layer above its own, as 'module -> target'."""
    from rheosim.layout import LAYERS, PLUGIN_LAYERS

    rank = {folder: i for i, (folder, _) in enumerate(LAYERS)}
    bad = []
    for name, path in known.items():
        here = layer_of(name)
        for target in imports_of(name, path, known):
            there = layer_of(target)
            if here == "top" or (here == "plugins" and there in (*PLUGIN_LAYERS, "plugins")):
                continue
            if here == "plugins" or there in ("top", "plugins") or rank[there] > rank[here]:
                bad.append(f"{name} -> {target}")
    return bad


def test_every_module_lives_in_a_declared_layer():
    from rheosim.layout import LAYERS

    folders = {folder for folder, _ in LAYERS}
    stray = [n for n in modules() if layer_of(n) not in folders | {"plugins", "top"}]
    assert stray == []
    top = sorted(n for n in modules() if layer_of(n) == "top")
    assert top == ["rheosim", "rheosim.__main__", "rheosim.layout"]
    assert {p.name for p in (ROOT / "framework").iterdir() if p.is_dir() and p.name != "__pycache__"} == folders


def test_no_module_imports_from_a_layer_above_it():
    assert upward_imports(modules()) == []


def test_the_layer_check_sees_an_upward_import(tmp_path):
    """A core module importing the Simulation, and a plugin importing the composer, are both found."""
    core = tmp_path / "bad_core.py"
    core.write_text("from rheosim.runtime.simulation import Simulation\n")
    plugin = tmp_path / "bad_plugin.py"
    plugin.write_text("def f():\n    from rheosim.compose.plan import label\n")
    known = dict(modules())
    known["rheosim.core.bad_core"] = core
    known["rheosim.plugins.potentials.bad_plugin"] = plugin
    bad = upward_imports(known)
    assert "rheosim.core.bad_core -> rheosim.runtime.simulation" in bad
    assert "rheosim.plugins.potentials.bad_plugin -> rheosim.compose.plan" in bad
    assert len(bad) == 2


def test_the_old_flat_paths_name_the_moved_modules():
    """``rheosim.simulation`` and the other pre-layer paths import the very module of the new path."""
    import importlib

    from rheosim.layout import MOVED

    for old, new in MOVED.items():
        assert importlib.import_module(old) is importlib.import_module(new), old
    from rheosim.runtime.simulation import Simulation
    assert Simulation.__module__ == "rheosim.runtime.simulation"
    assert importlib.import_module("rheosim.simulation").__spec__.name == "rheosim.runtime.simulation"
    from rheosim.cli import app
    from rheosim.cli.main import app as main_app
    assert app is main_app and type(app).__name__ == "Typer"
