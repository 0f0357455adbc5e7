"""``rheosim carry``: move a sweep store to another machine in one small file (pack, unpack)."""
from __future__ import annotations

from pathlib import Path

import typer
from rich.markup import escape

from rheosim.cli.common import _refuse, console

carry_app = typer.Typer(no_args_is_help=True, add_completion=False,
                        help="Carry a sweep to another machine: its done points (summary, final state) and the "
                             "checkpoints of its unfinished ones, without the time series (rheosim.results.store_carry).")


@carry_app.command("pack")
def carry_pack(store: Path = typer.Argument(..., help="sweep store"),
               out: Path = typer.Argument(..., help="carry file to write (a .zip)"),
               max_values: int = typer.Option(512, min=1, help="run variables with more values than this stay behind "
                                                              "(the summary scalars always travel)"),
               overwrite: bool = typer.Option(False, "--overwrite", help="replace an existing carry file")):
    """Pack a sweep store's done points and checkpoints into one file."""
    from rheosim.results.store import StoreError
    from rheosim.results.store_carry import pack

    try:
        rep = pack(store, out, max_values=max_values, overwrite=overwrite)
    except (StoreError, FileExistsError, ValueError, OSError) as err:
        _refuse(err)
    console.print(f"{escape(str(out))}: {len(rep.done)} done points, {len(rep.failed)} failed points, "
                  f"{len(rep.resume)} checkpoints ({out.stat().st_size / 1024:.0f} KiB)",
                  soft_wrap=True)


@carry_app.command("unpack")
def carry_unpack(carry: Path = typer.Argument(..., help="carry file (rheosim carry pack)"),
                 store: Path = typer.Argument(..., help="sweep store to add its points to (made if absent)")):
    """Add a carry file's points to a store of the same sweep; points the store has are kept."""
    from rheosim.results.store import StoreError
    from rheosim.results.store_carry import unpack

    if not carry.is_file():
        _refuse(FileNotFoundError(f"{carry}: no such carry file"))
    try:
        rep = unpack(carry, store)
    except (StoreError, OSError) as err:
        _refuse(err)
    console.print(f"{escape(str(store))}: {len(rep.done)} done points, {len(rep.failed)} failed points and "
                  f"{len(rep.resume)} checkpoints added, "
                  f"{len(rep.kept)} kept as they were; resume with `rheosim sweep <file> --out {escape(str(store))}`",
                  soft_wrap=True)
