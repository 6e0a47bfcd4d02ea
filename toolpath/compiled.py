"""The optional compiled parts (C files built as extension modules at install, called through ctypes).

``library(name, abi_symbol, abi)`` returns the loaded library of ``toolpath.<name>``, or None where it
was not built (setuptools builds the C files as optional extensions: without a C compiler the package
installs without them and every caller uses its numpy form), where ``TOOLPATH_NO_KERNEL=1`` asks for the
numpy forms, or where the build is stale (then with a warning: a library of another ABI would crash).
"""

from __future__ import annotations

import ctypes
import importlib
import os
import warnings

__all__ = ["library"]


def library(name: str, abi_symbol: str, abi: int, fallback: str) -> ctypes.CDLL | None:
    """``toolpath.<name>`` as a CDLL whose ``abi_symbol()`` returns ``abi``, or None (``fallback`` names
    the numpy code used instead, for the warning)."""
    if os.environ.get("TOOLPATH_NO_KERNEL", "") not in ("", "0"):
        return None
    try:
        module = importlib.import_module(f"toolpath.{name}")
    except ImportError:
        return None
    try:
        lib = ctypes.CDLL(module.__file__)
        found = getattr(lib, abi_symbol)
    except (OSError, AttributeError):     # unloadable, or older than the ABI function itself
        found = None
    if found is not None:
        found.restype = ctypes.c_int64
    if found is None or found() != abi:   # a stale build (an editable install after a C change)
        warnings.warn(f"toolpath: {module.__file__} is out of date (rebuild it with `pip install -e .`); "
                      f"using {fallback}")
        return None
    return lib
