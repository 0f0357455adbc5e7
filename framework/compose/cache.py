"""The loop modules on disk: named by a hash of their text, of the source of every module they
call and of the Numba version, so Numba's ``cache=True`` serves them across processes and an edit
to any component recompiles them; and their import."""
from __future__ import annotations

import hashlib
import importlib.util
import inspect
import os
import re
import sys
from dataclasses import dataclass, field
from pathlib import Path
from types import ModuleType

import numba

from rheosim.compose.generate import build
from rheosim.compose.plan import Arg


def cache_dir() -> Path:
    """Where generated loops live: $RHEOSIM_CACHE_DIR, else ~/.cache/rheosim/kernels."""
    root = os.environ.get("RHEOSIM_CACHE_DIR")
    path = Path(root) if root else Path.home() / ".cache" / "rheosim" / "kernels"
    path.mkdir(parents=True, exist_ok=True)
    return path


@dataclass
class Composition:
    """What was composed: the generated source, its hash, the loaded module, and ``args``, the
    run-time arguments of ``run_chunk`` in order, each with the component that declared it."""

    source: str
    key: str
    path: Path
    module: ModuleType
    components: dict[str, list[str]] = field(default_factory=dict)
    args: tuple[Arg, ...] = ()

    @property
    def run_chunk(self):
        return self.module.run_chunk

    @property
    def forces(self):
        return self.module.forces

    @property
    def arg_names(self) -> tuple[str, ...]:
        return tuple(a.name for a in self.args)

    def call(self, values: dict):
        """Run ``run_chunk`` with its arguments taken from ``values`` by name (a missing one is an
        error naming it and who declared it). The first call in a process compiles the loop, or
        loads it from the cache, under :func:`compiled_once`."""
        missing = [a for a in self.args if a.name not in values]
        if missing:
            raise KeyError("run_chunk arguments not bound: " + ", ".join(f"{a.name} ({a.owner})" for a in missing))
        args = [values[a.name] for a in self.args]
        run_chunk = self.module.run_chunk
        if not run_chunk.signatures:
            compiled_once(run_chunk, args, self.path)
        return run_chunk(*args)


def compiled_once(dispatcher, args, path: Path) -> None:
    """Compile ``dispatcher`` for ``args`` (or load it from Numba's cache) while holding a lock on
    ``path``: processes that start the same loop at once (the workers of a sweep, of a test run)
    compile it once, and the others wait and load what the first wrote. Where the file system
    has no locks, or the lock file cannot be made (a read-only cache), it compiles unlocked; once
    Numba's cache holds the loop (its index beside the module), processes load it without the lock."""
    sig = tuple(numba.typeof(a) for a in args)
    if any((path.parent / "__pycache__").glob(f"{path.stem}.run_chunk-*.nbi")):
        dispatcher.compile(sig)  # compiled before: every process loads it at once, no lock to queue on
        return
    try:
        import fcntl

        fh = open(path.with_suffix(".lock"), "a")
    except (ImportError, OSError):  # not POSIX, or a cache folder others filled and we may only read
        dispatcher.compile(sig)
        return
    with fh:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX)
        except OSError:
            pass  # a file system without locks: compile unlocked
        try:
            dispatcher.compile(sig)
        finally:
            try:
                fcntl.flock(fh, fcntl.LOCK_UN)
            except OSError:
                pass


_IMPORT = re.compile(r"^\s*(?:from\s+(\.*[\w.]*)\s+import|import\s+([\w.]+))", re.M)


_EXTERNAL = {"numba", "numpy", "scipy", "llvmlite", "pydantic", "xarray", "zarr", "dask", "pandas",
             "typer", "rich"}


def _kernel_imports(module: ModuleType, text: str) -> list[str]:
    """Modules imported by ``text`` that may hold kernels: rheosim's own, and any non-library
    module that uses Numba (a plugin's helpers), whatever package it lives in."""
    names = []
    for rel, absolute in _IMPORT.findall(text):
        name = rel or absolute
        if name.startswith("."):
            name = importlib.util.resolve_name(name, module.__package__ or "")
        top = name.split(".")[0]
        if top in _EXTERNAL or top in sys.stdlib_module_names:
            continue
        names.append(name)
    return names


def _dependency_text(source: str) -> str:
    """Source of every module the generated text calls into, followed transitively through the
    imports of modules that use Numba (the cache key: Numba itself does not track them)."""
    todo = sorted(set(re.findall(r"^from (\S+) import", source, re.M)))
    seen: dict[str, str] = {}
    while todo:
        name = todo.pop()
        if name in seen:
            continue
        try:
            mod = sys.modules.get(name) or importlib.import_module(name)
            text = inspect.getsource(mod)
        except (ImportError, OSError, TypeError):
            seen[name] = name
            continue
        if not (name.startswith("rheosim") or "numba" in text):
            continue  # plain Python: cannot change a compiled kernel
        seen[name] = text
        todo.extend(n for n in _kernel_imports(mod, text) if n not in seen)
    return "\n".join(f"# {name}\n{seen[name]}" for name in sorted(seen))




def compose(potentials, noise, boundary, integrator, observers, gap_check: bool = False,
            sort: str = "none", parallel: bool = False, near: bool = False) -> Composition:
    """Generate (or find in the cache) and import the loop module for these components.

    ``gap_check``: compile the gap-closure check in; ``sort``: the spatial sort; ``parallel``: the
    multithreaded loop; ``near``: the near list (see :func:`generate_source`)."""
    source, plan = build(potentials, noise, boundary, integrator, observers, gap_check=gap_check, sort=sort,
                         parallel=parallel, near=near)
    digest = hashlib.sha256()
    digest.update(source.encode())
    digest.update(_dependency_text(source).encode())
    digest.update(numba.__version__.encode())
    digest.update(str(numba.config.OPT).encode())  # a loop compiled at another NUMBA_OPT is another file
    key = digest.hexdigest()[:20]
    path = cache_dir() / f"loop_{key}.py"
    if not path.exists() or path.read_text() != source:
        tmp = path.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(source)
        os.replace(tmp, path)
    name = f"rheosim_loop_{key}"
    module = sys.modules.get(name)
    if module is None:
        spec = importlib.util.spec_from_file_location(name, path)
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        spec.loader.exec_module(module)
    names = {
        "potentials": [p.kind for p in potentials],
        "noise": [noise.kind] if noise is not None else [],
        "boundary": [boundary.kind],
        "integrator": [integrator.kind],
        "observers": [o.kind for o in observers],
    }
    return Composition(source=source, key=key, path=path, module=module, components=names,
                       args=tuple(plan.args))
