"""Compiled kernels: numba functions on flat arrays, no objects, no I/O.

Only geotri's public modules import from here, through :func:`deferred`:
importing numba and loading the compiled kernels takes most of a second,
so ``import geotri`` leaves it to the first call that needs a kernel.
"""
import importlib


def deferred(name):
    """The kernel module ``geotri._kernels.<name>``, imported when first used.

    >>> from geotri._kernels import deferred
    >>> deferred("predicates")
    <kernel module geotri._kernels.predicates, imported when first used>
    """
    return _DeferredModule(f"{__name__}.{name}")


class _DeferredModule:
    """Stands for a module; the first attribute read imports it."""

    def __init__(self, name):
        self._name = name
        self._module = None

    def __getattr__(self, attr):
        module = self._module
        if module is None:
            # import_module holds the import lock: a second thread waits for the first.
            module = self._module = importlib.import_module(self._name)
        value = getattr(module, attr)
        self.__dict__[attr] = value     # later reads are plain attribute reads
        return value

    def __repr__(self):
        return f"<kernel module {self._name}, imported when first used>"
