"""The compiled kernel's on-disk cache is keyed on the whole core's source."""

from __future__ import annotations

from pathlib import Path

import pytest

from quadavoid_app.core import _compile, kernel

pytestmark = pytest.mark.skipif(not _compile.COMPILED, reason="numba is not installed")


def test_the_kernel_is_cached_in_a_folder_named_after_the_core_source():
    path = Path(kernel.advance._cache._cache_path)
    assert path.is_relative_to(_compile._CACHE_DIR)
    assert _compile._CACHE_DIR.name.startswith("kernel-")


def test_an_edit_anywhere_in_the_core_names_another_folder(tmp_path, monkeypatch):
    core = tmp_path / "core"
    core.mkdir()
    (core / "a.py").write_text("x = 1\n")
    (core / "sub").mkdir()
    (core / "sub" / "b.py").write_text("y = 2\n")
    monkeypatch.setattr(_compile, "_CORE", core)
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "cache"))
    before = _compile._cache_dir()
    (core / "sub" / "b.py").write_text("y = 3\n")
    after = _compile._cache_dir()
    assert before != after
    assert before.parent == after.parent == tmp_path / "cache"


def test_a_borrowed_array_is_the_same_array_without_its_reference_count():
    import numpy as np

    @_compile.jit
    def double_through(a):
        b = _compile.borrow(a)
        for k in range(b.shape[0]):
            for j in range(b.shape[1]):
                b[k, j] *= 2.0
        return b.shape[0] * 10 + b.shape[1], b.strides[0], b[1, 2]

    a = np.arange(12.0).reshape(3, 4)[:, ::-1][:, :3]  # a view with negative strides
    expected = 2.0 * a
    shape, stride, value = double_through(a)
    assert (shape, stride, value) == (33, a.strides[0], expected[1, 2])
    assert np.array_equal(a, expected)


def _borrows_of_locals(source: str) -> list[str]:
    """``function: name`` for each ``borrow(name)`` whose name is not an argument of the
    function it is in (or is an argument assigned again before): numba frees a local
    array after its last use, which is the ``borrow`` call itself, so the borrowed
    array would point into freed memory for the rest of the call."""
    import ast

    found = []
    for fn in ast.walk(ast.parse(source)):
        if not isinstance(fn, ast.FunctionDef):
            continue
        params = {a.arg for a in fn.args.args + fn.args.kwonlyargs}
        assigned = {t.id for node in ast.walk(fn) if isinstance(node, ast.Assign)
                    for target in node.targets for t in ast.walk(target)
                    if isinstance(t, ast.Name)}
        for node in ast.walk(fn):
            if (isinstance(node, ast.Call) and isinstance(node.func, ast.Name)
                    and node.func.id == "borrow"):
                arg = node.args[0]
                if not (isinstance(arg, ast.Name) and arg.id in params - assigned):
                    found.append(f"{fn.name}: {ast.unparse(arg)}")
    return found


def test_the_rule_finds_a_borrowed_local():
    source = ("def f(a):\n    b = np.zeros(3)\n    g(borrow(a), borrow(b))\n"
              "def h(a):\n    a = a + 1\n    g(borrow(a))\n")
    assert _borrows_of_locals(source) == ["f: b", "h: a"]


def test_the_kernel_borrows_only_the_arrays_its_caller_holds():
    core = Path(_compile.__file__).parent
    found = {str(p.relative_to(core)): _borrows_of_locals(p.read_text())
             for p in sorted(core.rglob("*.py")) if p.name != "_compile.py"}
    assert {k: v for k, v in found.items() if v} == {}
