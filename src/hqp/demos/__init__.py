"""The interactive browser demo of hqp (``hqp demo``): prioritised control you can drag.

::

    from hqp.demos import build_app
    import viser

    server = viser.ViserServer(host="127.0.0.1", port=8080)
    app = build_app("panda", server)      # control loop at 100 Hz in its own thread
    ...
    app.stop(); server.stop()

Scenes (:data:`SCENES`): ``panda`` (default), ``planar``, ``dual_arm``,
``humanoid`` (the stack files of :mod:`hqp.stacks`), and the lecture's
``skiing``, ``legged``, ``torque`` and ``cspace``; any stack file with
``build_app(stack=path)`` (``hqp demo --stack FILE``). The demo only wires a
viser page to :mod:`hqp.robots`, :mod:`hqp.tasks`, :mod:`hqp.control`,
:mod:`hqp.planning` and :mod:`hqp.stacks`; see ``docs/demo.md``.

Modules, by concern: :mod:`~hqp.demos.app` (the app: loop, scene life cycle,
drawing, readouts), :mod:`~hqp.demos.commands` (what the page and scripts may
ask), :mod:`~hqp.demos.panel` (the control panel), :mod:`~hqp.demos.readouts`
(history, plots, status table), :mod:`~hqp.demos.verdicts` (met / gave way),
:mod:`~hqp.demos.ghost` (the second robot), :mod:`~hqp.demos.drivers`
(velocity and torque level), :mod:`~hqp.demos.scene`, :mod:`~hqp.demos.scenes`
and :mod:`~hqp.demos.lecture` (the scenes), :mod:`~hqp.demos.view` and
:mod:`~hqp.demos.nodes` (what is drawn), :mod:`~hqp.demos.browser` (the page
script: URL, help, PNG), :mod:`~hqp.demos.motion` (drag velocity),
:mod:`~hqp.demos.loop` (the fixed-rate loop).

The names below are imported on first use, so ``import hqp.demos.cli`` (the
``hqp demo`` command's arguments) does not load viser or the robots.
"""

from __future__ import annotations

from hqp._lazy import lazy_exports

_EXPORTS = {
    "FORMULATIONS": ".app",
    "App": ".app",
    "Panel": ".app",
    "build_app": ".app",
    "CommandQueue": ".loop",
    "FixedRateLoop": ".loop",
    "LoopSnapshot": ".loop",
    "LoopStats": ".loop",
    "PeriodMeter": ".loop",
    "DEFAULT_SCENE": ".scenes",
    "SCENES": ".scenes",
    "Scene": ".scenes",
    "Target": ".scenes",
    "make_scene": ".scenes",
    "scene_from_stack": ".scenes",
    "Verdict": ".verdicts",
}

__all__ = sorted(_EXPORTS)


__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS, globals())
