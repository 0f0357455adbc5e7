"""``python -m rheosim`` is the ``rheosim`` command."""
from rheosim.cli.app import app

app()
