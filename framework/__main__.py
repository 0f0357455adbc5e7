"""``python -m rheosim`` is the ``rheosim`` command."""
from rheosim.cli.main import app

app()
