"""The command line (``rheosim``, :mod:`.main`): typer verbs over the layers below.

``rheosim.cli.main.app`` is the typer application; ``from rheosim.cli import app`` (the path before the
layers) still gives it, loaded on first use.
"""


def __getattr__(name: str):
    if name == "app":
        from rheosim.cli.main import app

        return app
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
