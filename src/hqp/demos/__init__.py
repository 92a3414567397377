"""The interactive browser demo of hqp (``hqp demo``): prioritised control you can drag.

::

    from hqp.demos import build_app
    import viser

    server = viser.ViserServer(host="127.0.0.1", port=8080)
    app = build_app("panda", server)      # control loop at 100 Hz in its own thread
    ...
    app.stop(); server.stop()

Scenes (:data:`SCENES`): ``panda`` (default), ``planar``, ``dual_arm``,
``humanoid``. The demo only wires a viser page to :mod:`hqp.robots` and
:mod:`hqp.tasks` and :mod:`hqp.control`; see ``docs/demo.md``.

The names below are imported on first use, so ``import hqp.demos.cli`` (the
``hqp demo`` command's arguments) does not load viser or the robots.
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {
    "FORMULATIONS": ".app",
    "App": ".app",
    "Panel": ".app",
    "build_app": ".app",
    "CommandQueue": ".loop",
    "FixedRateLoop": ".loop",
    "LoopSnapshot": ".loop",
    "LoopStats": ".loop",
    "DEFAULT_SCENE": ".scenes",
    "SCENES": ".scenes",
    "Scene": ".scenes",
    "Target": ".scenes",
    "make_scene": ".scenes",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'hqp.demos' has no attribute {name!r}")
    value = getattr(importlib.import_module(module, __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))
