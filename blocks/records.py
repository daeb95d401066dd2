"""Named records of a block's parameters and state, as kernels see them.

The simulation hands each kernel its block's ``params`` and ``state`` as named tuples whose
fields are the dict keys, so a kernel reads ``s.theta`` and ``p.lam``. The tuple classes are
made on demand and live in this module under a name that spells their fields
(``Record__theta__P``): Numba's on-disk cache pickles them by that name, and a new process
recreates the class from the name alone (module ``__getattr__``).
"""

from __future__ import annotations

import keyword
from collections import namedtuple
from collections.abc import Iterable

_PREFIX = "Record__"
_made: dict[str, type] = {}


def valid_field(name: str) -> bool:
    """Whether ``name`` can be a record field: an identifier, no leading '_', no '__'."""
    return (
        isinstance(name, str)
        and name.isidentifier()
        and not keyword.iskeyword(name)
        and not name.startswith("_")
        and "__" not in name
    )


def record_type(fields: Iterable[str]) -> type:
    """The named-tuple class with ``fields`` (in that order)."""
    fields = tuple(fields)
    for f in fields:
        if not valid_field(f):
            raise ValueError(f"record field {f!r} must be an identifier without '_' prefix or '__'")
    return _make(_PREFIX + "__".join(fields))


def record(mapping: dict) -> tuple:
    """The named tuple of ``mapping``'s values, fields named by its keys."""
    return record_type(mapping.keys())(*mapping.values())


def _make(name: str) -> type:
    cls = _made.get(name)
    if cls is None:
        fields = [f for f in name[len(_PREFIX) :].split("__") if f]
        cls = namedtuple(name, fields)
        cls.__module__ = __name__
        _made[name] = cls
        globals()[name] = cls
    return cls


def __getattr__(name: str) -> type:
    if name.startswith(_PREFIX):
        return _make(name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
