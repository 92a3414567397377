"""The fast ``__init__`` of the tick's frozen records keeps every dataclass behaviour."""

from __future__ import annotations

import dataclasses
import inspect

import numpy as np
import pytest

from hqp._records import fast_init
from hqp.control import StepResult
from hqp.tasks import Constraint, Measurement, Objective, Tick


@dataclasses.dataclass(frozen=True)
class _Plain:
    a: int
    b: float = 2.0
    c: list = dataclasses.field(default_factory=list)


@fast_init
@dataclasses.dataclass(frozen=True)
class _Fast:
    a: int
    b: float = 2.0
    c: list = dataclasses.field(default_factory=list)


def test_a_fast_init_has_the_dataclass_signature_defaults_and_a_fresh_factory_value():
    assert str(inspect.signature(_Fast)) == str(inspect.signature(_Plain))
    one, two = _Fast(1), _Fast(1)
    assert (one.a, one.b, one.c) == (1, 2.0, [])
    assert one.c is not two.c  # default_factory called per instance
    assert _Fast(1, 3.0, [4]) == _Fast(a=1, b=3.0, c=[4]) != _Fast(1)
    assert repr(_Fast(1, c=[5])) == "_Fast(a=1, b=2.0, c=[5])"
    assert dataclasses.replace(one, b=5.0) == _Fast(1, 5.0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        one.a = 3  # type: ignore[misc]
    with pytest.raises(TypeError):
        _Fast()  # type: ignore[call-arg]


@pytest.mark.parametrize("cls", [Tick, Objective, Constraint, Measurement, StepResult])
def test_the_ticks_records_stay_frozen_dataclasses_with_their_fields(cls):
    fields = dataclasses.fields(cls)
    values = {f.name: np.zeros(2) for f in fields}
    record = cls(**values)
    assert all(getattr(record, f.name) is values[f.name] for f in fields)
    with pytest.raises(dataclasses.FrozenInstanceError):
        setattr(record, fields[0].name, None)


def test_fast_init_refuses_what_it_would_not_reproduce():
    @dataclasses.dataclass
    class Mutable:
        a: int

    @dataclasses.dataclass(frozen=True)
    class WithPostInit:
        a: int

        def __post_init__(self) -> None:
            pass

    @dataclasses.dataclass(frozen=True, kw_only=True)
    class KeywordOnly:
        a: int

    for cls in (Mutable, WithPostInit, KeywordOnly, int):
        with pytest.raises(TypeError):
            fast_init(cls)
