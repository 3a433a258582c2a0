"""Every docstring example in the package runs and gives what it says."""

from __future__ import annotations

import doctest
import importlib
import pkgutil

import pytest

import pdr

MODULES = sorted(
    m.name for m in pkgutil.walk_packages(pdr.__path__, "pdr.") if not m.name.startswith("pdr.commands.") and m.name != "pdr.__main__"
) + ["pdr"]


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name):
    mod = importlib.import_module(name)
    res = doctest.testmod(mod, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE, verbose=False)
    assert res.failed == 0, f"{name}: {res.failed} of {res.attempted} doctest examples failed"
