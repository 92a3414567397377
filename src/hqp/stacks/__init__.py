"""Stack files: a whole control problem in one YAML file, loaded, saved and run headless.

::

    from hqp.stacks import load_stack, run_stack, scene_files

    setup = load_stack(scene_files()["panda"])    # or any path
    robot, stack, controller = setup               # a StackSetup unpacks to these
    print(stack)                                   # the stack as an expression
    log = run_stack(setup, duration=2.0)           # targets/obstacles move as the file says
    log.write_csv("run.csv")

A file names the robot (a preset, or a URDF with an SRDF), the tasks and
limits with their parameters and targets, the obstacles, the stack (an
expression of :mod:`hqp.tasks.expressions` or a list of levels), the
controller options, presets of the order and hints for a viewer; see
``docs/stacks.md`` for the schema. The shipped files
(:func:`scene_files`: ``panda``, ``planar``, ``dual_arm``, ``humanoid``)
are the demo's scenes. ``hqp run FILE --duration S --out run.csv`` is the
command (:mod:`hqp.stacks.cli`).

The names below are imported on first use, so the ``hqp`` command's
argument parsing does not load the robots.
"""

from __future__ import annotations

from hqp._lazy import lazy_exports

_EXPORTS = {
    "FORMAT_VERSION": ".files",
    "Camera": ".files",
    "Gizmo": ".files",
    "RobotSpec": ".files",
    "StackSetup": ".files",
    "ViewHints": ".files",
    "dump_stack": ".files",
    "load_stack": ".files",
    "load_stack_text": ".files",
    "save_stack": ".files",
    "scene_file": ".files",
    "scene_files": ".files",
    "StackFileError": "._reader",
    "ENTRY_TYPES": ".entries",
    "EntryType": ".entries",
    "MOTION_TYPES": ".motion",
    "Fixed": ".motion",
    "Motion": ".motion",
    "Periodic": ".motion",
    "Waypoints": ".motion",
    "RunLog": ".run",
    "csv_columns": ".run",
    "run_stack": ".run",
}

__all__ = sorted(_EXPORTS)


__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS, globals())
