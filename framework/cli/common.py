"""What the command-line modules share: the console and the refusal (exit 2)."""
from __future__ import annotations

import typer
from rich.console import Console
from rich.markup import escape

console = Console()
OVERWRITE_HELP = "replace an existing --out (never an input of the command)"


def _refuse(err: Exception) -> None:
    """Print a refusal (SpecError, InputError, OutputError, ...) and exit with code 2."""
    console.print(f"[red]{escape(str(err))}[/red]", soft_wrap=True)  # unbroken: paths stay whole
    raise typer.Exit(2)
