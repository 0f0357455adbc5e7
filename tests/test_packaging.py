"""Every module of framework/ and plugins/ imports under its rheosim name (nothing left out of the wheel)."""
from __future__ import annotations

import importlib
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
MODULES = sorted(
    ["rheosim." + ".".join(p.relative_to(ROOT / "framework").with_suffix("").parts)
     for p in (ROOT / "framework").rglob("*.py") if p.name not in ("__init__.py", "__main__.py")]
    + ["rheosim.plugins." + ".".join(p.relative_to(ROOT / "plugins").with_suffix("").parts)
       for p in (ROOT / "plugins").rglob("*.py") if p.name != "__init__.py"])


@pytest.mark.parametrize("name", MODULES)
def test_module_importable_under_package_name(name):
    importlib.import_module(name)


def test_no_module_loaded_under_folder_names():
    import rheosim.runtime.simulation  # noqa: F401

    assert "framework" not in sys.modules and "plugins" not in sys.modules
    assert importlib.import_module("rheosim.plugins").__name__ == "rheosim.plugins"
