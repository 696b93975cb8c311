"""A lean SciPy import for the command line's processes (``wamopt run``).

SciPy (>= 1.17) does work at import that a run never needs: its array-API layer copies
numpy's namespace, importing numpy submodules on the way, it parses some 280 docstrings
to append notes to them, and ``scipy.optimize`` imports every solver it has, ``linprog``'s
and ``shgo``'s with ``scipy.fft`` and ``scipy.spatial``. :func:`lean_scipy_import` skips
these, through SciPy's internals; it does nothing where those differ. Imported by
:mod:`wamopt.cli` before anything imports SciPy; the library itself never calls it.
"""

from __future__ import annotations

import sys
import types

__all__ = ["lean_scipy_import"]


class _UnparsedDoc:
    """Stands in for SciPy's docstring parser (:func:`lean_scipy_import`): the docstring
    comes back as it was, the note appended to it is dropped."""

    def __init__(self, f: object) -> None:
        self._f = f
        self._doc = getattr(f, "__doc__", None) or ""
        self._notes: list[str] = []

    def __getitem__(self, section: str) -> list[str]:
        return self._notes

    def __str__(self) -> str:
        return "\n" + self._doc  # the caller drops the first line (a signature)

    def __getattr__(self, name: str) -> object:
        # anything else a newer SciPy asks of its parser: the real one's, not a crash
        from scipy._lib._docscrape import FunctionDoc

        return getattr(FunctionDoc(self._f), name)


class _LazySubmodule(types.ModuleType):
    """Stands in for a numpy submodule (:func:`lean_scipy_import`): imports the real one
    at the first attribute asked of it, and answers with the real one's."""

    def __getattr__(self, name: str) -> object:
        import importlib

        return getattr(importlib.import_module(self.__name__), name)


#: numpy submodules a run never uses that SciPy's array-API layer would import: together
#: a tenth of a second (numpy.f2py alone two thirds of it).
_UNUSED_NUMPY = ("f2py", "testing", "ma")

#: ``scipy.optimize``'s submodules a run never uses, with the names its package takes from
#: them: ``linprog`` (its interior-point method imports ``scipy.linalg.interpolative`` and
#: through it ``scipy.fft``) and ``shgo`` (``scipy.spatial``) — a third of the modules
#: ``import scipy.optimize`` loads.
_UNUSED_OPTIMIZE = {"_linprog": ("linprog", "linprog_verbose_callback"), "_shgo": ("shgo",)}


def _on_first_call(module: str, name: str) -> object:
    """Stands in for the function ``name`` of ``module`` in ``scipy.optimize``'s namespace
    (:func:`lean_scipy_import`): the first call imports the module, puts the real function
    in its place and returns what it returns."""

    def call(*args: object, **kwargs: object) -> object:
        import importlib

        import scipy.optimize

        real = getattr(importlib.import_module(module), name)
        setattr(scipy.optimize, name, real)
        return real(*args, **kwargs)

    call.__name__ = call.__qualname__ = name
    call.__doc__ = f"``{module}.{name}``, imported at its first call."
    return call


def lean_scipy_import() -> None:
    """Import SciPy's base the lean way, before anything else imports SciPy (>= 1.17):

    * its array-API layer copies numpy's namespace, every lazily loaded submodule included,
      which imports :data:`_UNUSED_NUMPY`: stand-ins take their place in the copy (and
      import the real module if ever used); numpy's own namespace stays as it was;
    * while ``scipy.optimize`` imports, SciPy parses the docstrings of some 280 functions
      to append a note to each (on their array-API or batch support), a tenth of the
      run's imports, for docstrings a run never shows: this process skips the notes (the
      functions, and SciPy's table of their array-API support for every module imported,
      stay as they are);
    * ``scipy.optimize`` imports without :data:`_UNUSED_OPTIMIZE`: their functions in its
      namespace import them at their first call.

    Does nothing if SciPy is imported already or has another layout."""
    if any(m.startswith("scipy") for m in sys.modules):
        return
    import numpy as np

    standins = [n for n in _UNUSED_NUMPY if n not in vars(np) and f"numpy.{n}" not in sys.modules]
    for name in standins:
        setattr(np, name, _LazySubmodule(f"numpy.{name}"))
    try:
        from scipy._lib import _array_api, _util
    except ImportError:  # pragma: no cover - another SciPy layout: nothing to skip
        return
    finally:
        for name in standins:
            if isinstance(vars(np).get(name), _LazySubmodule):
                delattr(np, name)
    for module in (_array_api, _util):  # the two that decorate with notes
        if hasattr(module, "FunctionDoc"):
            module.FunctionDoc = _UnparsedDoc
    _import_optimize_without_unused()


def _import_optimize_without_unused() -> None:
    """``import scipy.optimize`` with stand-ins for :data:`_UNUSED_OPTIMIZE` while it
    imports (its package takes names from them, nothing else does); the real modules
    import when used. A SciPy that takes other names from them imports as usual, later."""
    standins = {}
    for sub, names in _UNUSED_OPTIMIZE.items():
        full = f"scipy.optimize.{sub}"
        standins[full] = module = types.ModuleType(full)
        for name in names:
            setattr(module, name, _on_first_call(full, name))
    sys.modules.update(standins)
    try:
        import scipy.optimize
    except ImportError:  # a SciPy that takes more from them: nothing imported
        for name in [m for m in sys.modules if m.startswith("scipy.optimize")]:
            del sys.modules[name]
        return
    finally:
        for full, module in standins.items():
            if sys.modules.get(full) is module:
                del sys.modules[full]
    for full, module in standins.items():  # no stand-in stays as the package's attribute
        sub = full.rsplit(".", 1)[1]
        if getattr(scipy.optimize, sub, None) is module:
            delattr(scipy.optimize, sub)
