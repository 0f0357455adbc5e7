"""What a command reads, checked before it is parsed: a text file, or a zarr store of the right kind.

Each check raises :class:`InputError` with a message that names the path, what is wrong and
what to give instead; the command line turns it into exit code 2 (no traceback).
"""
from __future__ import annotations

from pathlib import Path

from rheosim.results.outputs import store_kind

_MADE_BY = {"sweep": "`rheosim sweep` or `rheosim converge`", "recipe": "`rheosim recipe`", "run": "`rheosim run`"}


class InputError(RuntimeError):
    """An input path that cannot be used (missing, a folder, binary, empty, the wrong kind of store)."""


def check_text_file(path: str | Path, what: str = "scene file") -> Path:
    """``path`` if it is a readable, non-empty UTF-8 text file; else InputError saying why."""
    path = Path(path)
    if not path.exists():
        raise InputError(f"{path}: no such file; give the path of a TOML {what}")
    if path.is_dir():
        kind = store_kind(path)
        extra = f" (a {kind} store)" if kind and kind != "zarr" else " (a zarr store)" if kind else ""
        raise InputError(f"{path}: is a folder{extra}, not a {what}; give the TOML file itself")
    try:
        raw = path.read_bytes()
    except OSError as err:
        raise InputError(f"{path}: cannot be read ({err.strerror or err})") from None
    if not raw.strip():
        raise InputError(f"{path}: is empty; a {what} needs at least its [system] and [[potentials]] tables")
    try:
        if b"\x00" in raw:
            raise UnicodeDecodeError("utf-8", raw, raw.index(b"\x00"), raw.index(b"\x00") + 1, "NUL byte")
        raw.decode("utf-8")
    except UnicodeDecodeError as err:
        raise InputError(f"{path}: is not a text file (byte {err.start} is not UTF-8 text); "
                         f"give a TOML {what}") from None
    return path


def _sub_stores(path: Path, folder: str) -> list[str]:
    sub = path / folder
    if not sub.is_dir():
        return []
    return sorted(p.name for p in sub.iterdir() if not p.name.startswith(".") and (p / "zarr.json").exists())


def check_store(path: str | Path, want: tuple[str, ...], verb: str) -> str:
    """The kind of store at ``path`` (see :func:`rheosim.results.outputs.store_kind`) if it is one of
    ``want``; else InputError naming the path, what it is and what ``verb`` needs."""
    path = Path(path)
    need = " or ".join(f"a {w} store" for w in want)
    if not path.exists():
        raise InputError(f"{path}: no such store; `rheosim {verb}` needs {need}")
    if not path.is_dir():
        raise InputError(f"{path}: is a file, not a zarr store; `rheosim {verb}` needs {need}")
    kind = store_kind(path)
    if kind is None:
        raise InputError(f"{path}: is a folder but not a zarr store (no zarr.json); `rheosim {verb}` needs {need}")
    if kind in want:
        return kind
    if kind == "recipe":
        keys = _sub_stores(path, "sweeps")
        hint = (f"give one of its sweeps, e.g. {path / 'sweeps' / keys[0]}" + (f" (it has: {', '.join(keys)})"
                if len(keys) > 1 else "")) if keys else "it holds no sweep yet"
        raise InputError(f"{path}: is a recipe store, not a sweep store; {hint}")
    made = f" (made by {_MADE_BY[kind]})" if kind in _MADE_BY else ""
    what = {"run": "a single run's store", "sweep": "a sweep store", "figure": "a recipe's figure data",
            "zarr": "a zarr store rheosim did not make"}[kind]
    raise InputError(f"{path}: is {what}{made}; `rheosim {verb}` needs {need}")


__all__ = ["InputError", "check_store", "check_text_file"]
