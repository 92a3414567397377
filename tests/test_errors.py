"""Every exception class of the library derives from ``hqp.HQPError`` (a walk over the package).

Bad input is also a ``ValueError`` (``hqp.errors.InvalidInputError``), so
``except ValueError`` and ``except hqp.HQPError`` both catch it; each class
is reachable from ``hqp.errors`` or the sub-package that raises it.
"""

from __future__ import annotations

import importlib
import inspect
import pkgutil
import types

import pytest

import hqp
from hqp import errors


def exception_classes(package: types.ModuleType) -> dict[type, str]:
    """Every exception class defined in ``package`` or its modules -> the module defining it."""
    found: dict[type, str] = {}
    modules = [package]
    if hasattr(package, "__path__"):
        for info in pkgutil.walk_packages(package.__path__, package.__name__ + "."):
            if not info.name.endswith("__main__"):  # `python -m hqp` runs the CLI
                modules.append(importlib.import_module(info.name))
    for module in modules:
        for obj in vars(module).values():
            if (
                inspect.isclass(obj)
                and issubclass(obj, BaseException)
                and obj.__module__.startswith(package.__name__)
            ):
                found[obj] = obj.__module__
    return found


CLASSES = exception_classes(hqp)


def test_the_walk_finds_the_librarys_exception_classes_in_every_layer():
    names = {cls.__name__ for cls in CLASSES}
    assert len(CLASSES) >= 20
    # the core, the robots, the stacks and the scenarios each define or raise their own
    assert {
        "InvalidLevelError",
        "StaleStateError",
        "StackFileError",
        "UnknownScenarioError",
    } <= names


@pytest.mark.parametrize("cls", sorted(CLASSES, key=lambda c: c.__name__), ids=lambda c: c.__name__)
def test_every_exception_class_of_the_library_derives_from_hqp_error(cls):
    assert issubclass(cls, hqp.HQPError), f"{cls.__module__}.{cls.__name__}"
    if issubclass(cls, errors.InvalidInputError):
        assert issubclass(cls, ValueError)


def test_the_walk_flags_an_exception_class_outside_the_hierarchy():
    module = types.ModuleType("hqp_fake")

    class StrayError(RuntimeError):
        pass

    StrayError.__module__ = "hqp_fake"
    module.StrayError = StrayError
    module.Fine = type("Fine", (hqp.HQPError,), {"__module__": "hqp_fake"})
    found = exception_classes(module)
    assert set(found) == {StrayError, module.Fine}
    assert [cls for cls in found if not issubclass(cls, hqp.HQPError)] == [StrayError]


def test_bad_input_is_caught_as_value_error_and_as_hqp_error():
    with pytest.raises(ValueError) as info:
        hqp.Level([[1.0, float("nan")]], [0.0])
    assert isinstance(info.value, hqp.HQPError) and isinstance(info.value, hqp.InvalidLevelError)
