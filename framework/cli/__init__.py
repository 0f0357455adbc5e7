"""The command line (``rheosim``, :mod:`.app`): typer verbs over the layers below."""
