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
:mod:`hqp.tasks`; see ``docs/demo.md``.
"""

from .app import FORMULATIONS, App, Panel, build_app
from .loop import CommandQueue, FixedRateLoop, LoopSnapshot, LoopStats
from .scenes import DEFAULT_SCENE, SCENES, Scene, Target, make_scene

__all__ = [
    "DEFAULT_SCENE",
    "FORMULATIONS",
    "SCENES",
    "App",
    "CommandQueue",
    "FixedRateLoop",
    "LoopSnapshot",
    "LoopStats",
    "Panel",
    "Scene",
    "Target",
    "build_app",
    "make_scene",
]
