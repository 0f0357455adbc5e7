"""Where a command writes: checked before anything runs, written beside and renamed into place.

The rules every writing verb (``run``, ``sweep``, ``recipe``, ``converge``, ``export``) follows:

* an existing output is refused unless ``--overwrite`` is given; a sweep, recipe or converge
  store of the same sweep (recipe: the same mode) is *resumed* instead, as before;
* an output is never one of the command's inputs, nor a folder holding one, nor inside an input
  store (even with ``--overwrite``), and a folder that is not a zarr store is never replaced
  (an empty one is);
* the parent folder must already exist and be writable: it is never created (a typo in a path
  would otherwise make folders silently), and writability is tested by making and removing a
  hidden probe folder in it, so ``/proc/x.zarr`` or ``afile.txt/x.zarr`` are refused at once;
* the final write goes to a hidden sibling ``.NAME.<hex>.tmp`` that is renamed into place, so
  a kill -9 during the write leaves the target as it was (absent, or the old output) and at
  most a hidden ``.tmp`` beside it; a replaced output is removed after the rename;
* if that write fails anyway (the disk filled, the folder went away), :func:`save` writes the
  results to a fallback — the current folder, else ``$TMPDIR``, unless that is the folder that
  failed — and says where.

:class:`OutputError` (a refusal, before anything runs) maps to exit code 2 on the command line;
:data:`EXIT_SAVED_ELSEWHERE` is the exit code of a run whose results went to a fallback.
"""
from __future__ import annotations

import json
import os
import shutil
import tempfile
import uuid
from pathlib import Path
from typing import Callable, Iterable

EXIT_SAVED_ELSEWHERE = 4  # the results were saved, but not where asked


class OutputError(RuntimeError):
    """An output path refused before anything runs (the message names it and what to do)."""


def zarr_attrs(path: Path) -> dict | None:
    """The root attributes of a zarr v3 store, or None if ``path`` is not one."""
    try:
        return json.loads((Path(path) / "zarr.json").read_text()).get("attributes", {})
    except (OSError, ValueError, AttributeError):
        return None


def store_kind(path: str | Path) -> str | None:
    """'sweep', 'recipe', 'run' (one run's Dataset, or a sweep point's ``runs/<key>``), 'figure' (a
    recipe's plotted data) or 'zarr' (another store); None if ``path`` is not a zarr store."""
    attrs = zarr_attrs(Path(path))
    if attrs is None:
        return None
    if "sweep" in attrs:
        return "sweep"
    if "recipe_mode" in attrs:
        return "figure" if "recipe" in attrs else "recipe"  # figures/<name> of a recipe store: "figure"
    if "spec" in attrs:
        return "run"
    return "zarr"


def _inside(child: Path, parent: Path) -> bool:
    return child == parent or parent in child.parents


def named(path: str | Path, flag: str = "--out") -> Path:
    """``path``, refused (OutputError) when it names no file: empty, '.', '..' or a root."""
    path = Path(path)
    if path.name in ("", ".", ".."):
        raise OutputError(f"{flag} {str(path)!r}: names no file or store; give a path such as out.zarr")
    return path


def check_output(path: str | Path, *, inputs: Iterable[str | Path] = (), overwrite: bool = False,
                 resume: Callable[[Path], bool] | None = None, flag: str = "--out",
                 mismatch: Callable[[Path], str] | None = None) -> Path:
    """Refuse ``path`` as an output (OutputError) unless the rules of the module docstring allow it.

    ``inputs``: the files and stores the command reads; ``resume(path)``: True when the existing
    ``path`` is this command's own store, to be resumed (then it is no error that it exists);
    ``mismatch(path)``: why an existing store of the command's kind is not its own ("" if no reason).
    Returns ``path``. Nothing is created or removed (see :func:`clear_for_overwrite`).
    """
    path = named(path, flag)
    where = path.resolve()
    for item in inputs:
        if item is None:
            continue
        src = Path(item).resolve()
        if _inside(src, where) or (_inside(where, src) and src.is_dir()):
            what = "is" if src == where else "holds" if _inside(src, where) else "is inside"
            raise OutputError(f"{flag} {path}: {what} this command's input {item}; choose another {flag}")
    if path.is_symlink() or path.exists():
        if resume is not None and path.is_dir() and resume(path):
            return path
        if path.is_dir() and not path.is_symlink() and zarr_attrs(path) is None and any(path.iterdir()):
            raise OutputError(f"{flag} {path}: is a folder that is not a zarr store; rheosim replaces only "
                              f"its own stores (and files), even with --overwrite: choose another {flag}")
        if not overwrite:
            kind = store_kind(path)
            what = f"a {kind} store" if kind and kind != "zarr" else "a zarr store" if kind else \
                "a folder" if path.is_dir() else "a file"
            why = mismatch(path) if mismatch is not None and kind else ""
            what = f"{what}: {why}" if why else what
            raise OutputError(f"{flag} {path}: exists ({what}); pass --overwrite to replace it, "
                              f"or choose another {flag}")
    parent = where.parent
    holder = next((p for p in where.parents if (p / "zarr.json").is_file()), None)
    if holder is not None:
        raise OutputError(f"{flag} {path}: is inside the zarr store {holder}, which rheosim does not write "
                          f"into; choose a path outside it")
    if not parent.exists():
        raise OutputError(f"{flag} {path}: the folder {parent} does not exist; create it first "
                          f"(mkdir -p {parent}) — rheosim does not make folders")
    if not parent.is_dir():
        raise OutputError(f"{flag} {path}: {parent} is not a folder; choose another {flag}")
    probe = parent / f".{path.name}.{uuid.uuid4().hex[:8]}.probe"
    try:
        probe.mkdir()
        probe.rmdir()
    except OSError as err:
        raise OutputError(f"{flag} {path}: cannot write in {parent} ({err.strerror or err}); "
                          f"choose a writable {flag}") from None
    return path


def remove(path: Path) -> None:
    """Remove a file, link or folder (what --overwrite replaces)."""
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path)
    elif path.is_symlink() or path.exists():
        path.unlink()


def clear_for_overwrite(path: Path, resumed: bool) -> None:
    """With --overwrite on a store that is built in place (sweeps, recipes): remove the old one
    (checked by :func:`check_output` first) unless it is being resumed."""
    if not resumed and (path.is_symlink() or path.exists()):
        remove(path)


def prepare_store(path: str | Path, *, inputs: Iterable[str | Path] = (), overwrite: bool = False, kind: str,
                  digest: str | None = None, mode: str | None = None, companions: dict | None = None) -> bool:
    """Check (then, with --overwrite, clear) the store a sweep, recipe or converge builds in place.

    The store is resumed if it is a ``kind`` store of the same sweep (``digest``) or recipe
    ``mode``; ``companions`` ({flag: path}: a picture, a table) are files written next to it,
    which may be rewritten when the store is resumed. Everything is checked before anything is
    removed. Returns True if the store is resumed.
    """
    path = Path(path)

    def own(p: Path) -> bool:
        attrs = zarr_attrs(p)
        if attrs is None or store_kind(p) != kind:
            return False
        if digest is not None and attrs.get("sweep_digest") != digest:
            return False
        return mode is None or attrs.get("recipe_mode") == mode

    def mismatch(p: Path) -> str:
        attrs = zarr_attrs(p) or {}
        if store_kind(p) != kind:
            return ""
        if mode is not None and attrs.get("recipe_mode") != mode:
            return f"it holds {attrs.get('recipe_mode')!r}-mode results and this is a {mode!r} run"
        if digest is not None and attrs.get("sweep_digest") != digest:
            name = attrs.get("sweep_name") or attrs.get("name")
            return f"of another sweep{f' ({name!r})' if name else ''}, whose grid or base scene differs from this one"
        return ""

    check_output(path, inputs=inputs, overwrite=overwrite, resume=own, mismatch=mismatch)
    resumed = path.is_dir() and own(path)
    for flag, other in (companions or {}).items():
        check_output(other, inputs=[*inputs, path], overwrite=overwrite or resumed, flag=flag)
    clear_for_overwrite(path, resumed)
    return resumed


def replace_atomically(write: Callable[[Path], None], path: str | Path) -> Path:
    """``write(tmp)`` to a hidden sibling, then rename it to ``path`` (an old ``path`` is moved
    aside first and removed after); a failed or killed write leaves ``path`` untouched."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{uuid.uuid4().hex[:8]}.tmp")
    try:
        write(tmp)
    except BaseException:
        if tmp.exists():
            remove(tmp)
        raise
    if path.is_symlink() or path.exists():
        old = path.with_name(f".{path.name}.{uuid.uuid4().hex[:8]}.old")
        os.replace(path, old)
        os.replace(tmp, path)
        remove(old)
    else:
        os.replace(tmp, path)
    return path


def fallback_paths(path: Path) -> list[Path]:
    """Where :func:`save` tries when ``path`` fails: the current folder, then $TMPDIR (either
    left out when it is the folder that just failed), as ``rheosim_unsaved_<hex>_<name>``."""
    name = f"rheosim_unsaved_{uuid.uuid4().hex[:6]}_{path.name}"
    out = [Path.cwd() / name, Path(tempfile.gettempdir()) / name]
    return [p for i, p in enumerate(out) if p.parent.resolve() != path.parent.resolve() and p not in out[:i]]


def save(write: Callable[[Path], None], path: str | Path) -> tuple[Path, str | None]:
    """Write atomically to ``path``; if that fails, to a fallback. Returns (where, problem):
    ``problem`` is None on success, else a message naming ``path``, the error and the fallback.
    Raises OutputError if no fallback works either."""
    path = Path(path)
    try:
        return replace_atomically(write, path), None
    except OSError as err:
        first = f"could not write {path} ({err.strerror or err})"
    for alt in fallback_paths(path):
        try:
            replace_atomically(write, alt)
        except OSError:
            continue
        return alt, f"{first}; the results were saved to {alt} instead (move them where you want them)"
    raise OutputError(f"{first}, nor in the current folder or {tempfile.gettempdir()}: the results are lost")


def unique_sibling(path: Path) -> Path:
    """``path`` if it does not exist, else ``stem.1.suffix``, ``stem.2.suffix``, ... (never an existing file)."""
    if not (path.exists() or path.is_symlink()):
        return path
    k = 1
    while True:
        alt = path.with_name(f"{path.stem}.{k}{path.suffix}")
        if not (alt.exists() or alt.is_symlink()):
            return alt
        k += 1
