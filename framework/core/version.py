"""The package version (the same number as pyproject.toml's [project] version)."""
__version__ = "0.1.0"
