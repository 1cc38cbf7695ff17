"""Names a package imports when first used (PEP 562), so that importing it runs nothing:
``import codec`` and ``--help`` load no numba, ``codec.export.terrain`` no writer."""
import importlib
import sys
from collections.abc import Callable
from typing import Any


def lazy_names(package: str, homes: dict[str, str]) -> Callable[[str], Any]:
    """The module ``__getattr__`` of ``package``: each name of ``homes`` imported from its
    submodule (``homes[name]``) when first asked for, then kept in the package."""
    def __getattr__(name: str) -> Any:
        if name not in homes:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(f".{homes[name]}", package), name)
        setattr(sys.modules[package], name, value)
        return value
    return __getattr__
