"""The Python API of ``import quadavoid_app``: its docstring examples run, and the import stays light."""

from __future__ import annotations

import doctest
import subprocess
import sys

import quadavoid_app
from quadavoid_app import notebook


def test_the_docstring_examples_run():
    failed, attempted = doctest.testmod(notebook, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert attempted >= 20 and failed == 0


def test_every_exported_name_resolves_and_each_function_has_an_example():
    for name in quadavoid_app.__all__:
        value = getattr(quadavoid_app, name)
        if callable(value) and getattr(value, "__module__", "") == notebook.__name__:
            assert ">>> " in (value.__doc__ or ""), name


def test_import_is_light():
    code = ("import sys, quadavoid_app; heavy = {'numba', 'pandas', 'matplotlib', 'fastapi', 'viser'}; "
            "print(sorted(heavy & set(sys.modules)))")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert p.returncode == 0, p.stderr
    assert p.stdout.strip() == "[]"
