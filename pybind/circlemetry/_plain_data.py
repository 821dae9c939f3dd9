"""Dataclass-like behaviour for the result and spec types of the C++ core.

Every bound class lists its data fields in ``_fields``; :func:`install` gives each such class
``to_dict()`` (nested plain Python: dicts, lists, floats, strings — ready for ``json.dumps``),
a field-wise ``__eq__`` and a readable ``__repr__`` (unless the class defines its own).
"""

from __future__ import annotations

import enum
from types import ModuleType
from typing import Any

import numpy as np


def plain(value: Any) -> Any:
    """Convert a field value to plain Python data (what ``to_dict`` puts in the dict)."""
    if hasattr(value, "_fields") and hasattr(value, "to_dict"):
        return value.to_dict()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, enum.Enum) or type(value).__name__ in _ENUM_NAMES:
        return str(value.name).lower()
    if isinstance(value, dict):
        return {k: plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    return value


_ENUM_NAMES: set[str] = set()


def _to_dict(self: Any) -> dict[str, Any]:
    return {name: plain(getattr(self, name)) for name in type(self)._fields}


def _eq(self: Any, other: Any) -> Any:
    if type(other) is not type(self):
        return NotImplemented
    return all(_field_equal(getattr(self, f), getattr(other, f)) for f in type(self)._fields)


def _field_equal(a: Any, b: Any) -> bool:
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return bool(np.array_equal(a, b))
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return len(a) == len(b) and all(_field_equal(x, y) for x, y in zip(a, b))
    return bool(a == b)


def _repr(self: Any) -> str:
    def short(v: Any) -> str:
        if isinstance(v, np.ndarray):
            return np.array2string(v, precision=6, separator=", ").replace("\n", "")
        return repr(v)

    fields = ", ".join(f"{name}={short(getattr(self, name))}" for name in type(self)._fields)
    return f"{type(self).__name__}({fields})"


def install(module: ModuleType) -> None:
    """Give every class of ``module`` that has ``_fields`` the plain-data methods."""
    for obj in vars(module).values():
        if isinstance(obj, type) and hasattr(obj, "__members__") and hasattr(obj, "name"):
            _ENUM_NAMES.add(obj.__name__)  # pybind11 enums are not enum.Enum subclasses
    for obj in vars(module).values():
        if not isinstance(obj, type) or "_fields" not in obj.__dict__:
            continue
        setattr(obj, "to_dict", _to_dict)
        # Classes that define their own (Camera) keep them.
        if "__eq__" not in obj.__dict__:
            setattr(obj, "__eq__", _eq)
            setattr(obj, "__hash__", None)
        if "__repr__" not in obj.__dict__:
            setattr(obj, "__repr__", _repr)
