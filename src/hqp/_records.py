"""A faster ``__init__`` for the frozen dataclasses a control tick creates.

A frozen dataclass's generated ``__init__`` sets each field through
``object.__setattr__`` (the class's own ``__setattr__`` refuses): about 0.25 µs
a field, 4 µs for a :class:`hqp.control.StepResult`. A tick makes a handful of
such records (its ``Tick``, each task's ``Objective``, each limit's
``Constraint`` and ``Measurement``, the ``StepResult``), so :func:`fast_init`
gives them an ``__init__`` with the same signature that writes the fields
into the instance's ``__dict__`` directly. Everything else stays the
dataclass's: fields, ``__eq__``, ``__repr__``, ``dataclasses.replace``, and
the refusal to set an attribute afterwards.
"""

from __future__ import annotations

import dataclasses
from typing import TypeVar

__all__ = ["fast_init"]

T = TypeVar("T")


class _Factory:
    """The default of a ``default_factory`` parameter (shown as dataclasses shows it)."""

    def __repr__(self) -> str:
        return "<factory>"


_FACTORY = _Factory()


def fast_init(cls: type[T]) -> type[T]:
    """Give the frozen dataclass ``cls`` an ``__init__`` that writes its instance dict.

    The signature is the generated one: the same parameters in the same order,
    the same defaults (a ``default_factory`` is called per instance).

    Raises:
        TypeError: ``cls`` is not a frozen dataclass with an instance dict, or has
            what the fast ``__init__`` does not reproduce (``__post_init__``,
            keyword-only or ``InitVar`` fields, fields left out of ``__init__``).
    """
    params = getattr(cls, "__dataclass_params__", None)
    if params is None or not params.frozen:
        raise TypeError(f"fast_init needs a frozen dataclass, got {cls!r}")
    if hasattr(cls, "__post_init__") or hasattr(cls, "__slots__"):
        raise TypeError(f"fast_init does not reproduce __post_init__ or __slots__ ({cls!r})")
    namespace: dict[str, object] = {"_FACTORY": _FACTORY}
    args, lines = [], ["    d = self.__dict__"]
    for f in dataclasses.fields(cls):
        if not f.init or f.kw_only:
            raise TypeError(f"fast_init: field {f.name!r} of {cls!r} is keyword-only or not init")
        if f.default is not dataclasses.MISSING:
            namespace[f"_default_{f.name}"] = f.default
            args.append(f"{f.name}=_default_{f.name}")
        elif f.default_factory is not dataclasses.MISSING:
            namespace[f"_factory_{f.name}"] = f.default_factory
            args.append(f"{f.name}=_FACTORY")
            lines.append(f"    if {f.name} is _FACTORY:")
            lines.append(f"        {f.name} = _factory_{f.name}()")
        else:
            args.append(f.name)
        lines.append(f"    d[{f.name!r}] = {f.name}")
    source = f"def __init__(self, {', '.join(args)}):\n" + "\n".join(lines) + "\n"
    # The source names only the class's own fields (identifiers) and defaults by reference.
    exec(source, namespace)
    init = namespace["__init__"]
    init.__qualname__ = f"{cls.__qualname__}.__init__"  # type: ignore[attr-defined]
    init.__doc__ = cls.__init__.__doc__
    init.__annotations__ = dict(cls.__init__.__annotations__)  # type: ignore[attr-defined]
    cls.__init__ = init  # type: ignore[misc]
    return cls
