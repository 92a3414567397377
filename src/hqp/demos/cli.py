"""``hqp demo [scene]``: the interactive browser demo's command (registered by :mod:`hqp.cli`).

Importing this module is cheap (argparse and the scene descriptions); the
demo itself (viser, the robots) is imported when the command runs.
"""

from __future__ import annotations

import argparse
import signal
import sys
import textwrap
import threading
from typing import Any

from hqp.solve import BACKENDS

SCENE_HELP = {
    "panda": "Franka Panda with its meshes: drag the end-effector target and two obstacle "
    "spheres, add or remove obstacles (default)",
    "planar": "the lecture's 2-D case: a redundant planar arm, a target and an obstacle "
    "(priority swap, the alpha-blend of backend 'successive')",
    "dual_arm": "two Pandas: drag the master's target, the slave keeps its pose relative to "
    "the master and both avoid each other",
    "humanoid": "Unitree G1 on a floating base: feet held, CoM kept over the support polygon "
    "while you drag a hand target",
    "skiing": "the lecture's skiing robot: stability first, a periodic inclination second; "
    "the lean saturates at the skis' margin",
    "legged": "Solo12 on three feet, the fourth lifted: drag its lean over the stance triangle",
    "torque": "torque level: the Panda under virtual forces or impedance control, an obstacle "
    "by the elbow, forward dynamics",
    "cspace": "the 2-link arm beside its configuration-space map: a planned path, or the "
    "on-line controller alone stalling in front of the obstacle",
}

DEMO_DESCRIPTION = """\
Start the interactive demo in a local web server and print its URL; open it in a
browser (several tabs see the same robot). Stop with Ctrl-C.

scenes:
{scenes}

In the page: the Readouts (left) say for every task whether it is met or gave way
(and to what), for every limit whether it holds, with the tolerances; the Solver
folder picks the backend (every entry of hqp.BACKENDS), one of the lecture's
obstacle formulas (stacked levels, exact, redefined space, approximate,
task-priority transition; where the scene has a collision limit) and the QP
solver of backend 'hqp'; Priorities has presets such as 'tracking over obstacle'
and up/down buttons per level (switches are blended); "Compare: ghost robot"
runs a second, translucent robot with another backend, formula, solver or order
from the same targets and obstacles; Parameters holds gains, distances, alpha,
lambda(d), damping, control rate and blend time. Drag the gizmos to move targets
and obstacles. Keys: space pause, s step, r reset, shift+r reset all, ? help.
The address bar keeps the state (?scene=humanoid&backend=hqp&order=...); the
history downloads as CSV and the plots as PNG.

The server listens on 127.0.0.1 (this machine only) unless you pass --host; use
--host 0.0.0.0 to let other machines connect (anyone who can reach the port can
drive the demo).
"""


def _scene_list() -> str:
    return "\n".join(
        textwrap.fill(text, 84, initial_indent=f"  {name:<10}", subsequent_indent=" " * 12)
        for name, text in SCENE_HELP.items()
    )


def add_parser(sub: Any) -> argparse.ArgumentParser:
    """Register ``hqp demo`` on the ``hqp`` command's subparsers."""
    demo = sub.add_parser(
        "demo",
        help="start the interactive browser demo (scenes: " + ", ".join(SCENE_HELP) + ")",
        description=DEMO_DESCRIPTION.format(scenes=_scene_list()),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    demo.add_argument(
        "scene", nargs="?", default="panda", choices=list(SCENE_HELP),
        help="scene to start with (default: panda)",
    )  # fmt: skip
    demo.add_argument(
        "--host", default="127.0.0.1",
        help="address to listen on (default: 127.0.0.1, this machine only)",
    )  # fmt: skip
    demo.add_argument(
        "--port", type=int, default=8080,
        help="port to listen on (default: 8080; the next free one if taken; 0: any free port)",
    )  # fmt: skip
    demo.add_argument("--rate", type=float, default=100.0, help="control rate in Hz (default: 100)")
    demo.add_argument(
        "--backend", default="hqp", choices=list(BACKENDS),
        help="solver backend to start with (default: hqp)",
    )  # fmt: skip
    demo.add_argument(
        "--obstacles", type=int, default=2, metavar="N",
        help="number of obstacle spheres in the panda scene (default: 2)",
    )  # fmt: skip
    demo.add_argument(
        "--animate", action="store_true", help="move the target on a circle from the start"
    )
    demo.add_argument(
        "--stack", default=None, metavar="FILE",
        help="start with a stack file (hqp.stacks, docs/stacks.md) as an extra scene",
    )  # fmt: skip
    demo.add_argument(
        "--full-rendering", action="store_true",
        help="draw with viser's environment map and shadows (nicer; needs a GPU in the "
        "browser, software WebGL draws it about 3x slower); also a checkbox in the page",
    )  # fmt: skip
    demo.add_argument(
        "--measure", type=float, default=None, metavar="SECONDS",
        help="run for SECONDS (after 1 s of warm-up) with the target animated, print the "
        "achieved loop rate and tick-time percentiles, and exit",
    )  # fmt: skip
    demo.set_defaults(run=run_demo)
    return demo


def start_server(host: str, port: int) -> Any:
    """A viser server on ``host:port``, host always explicit (viser's default is 0.0.0.0)."""
    import viser

    from hqp.demos import _viser_threads

    _viser_threads.install()  # before the server makes its buffers
    return viser.ViserServer(host=host, port=port, verbose=False)


def run_demo(args: argparse.Namespace, *, stop: threading.Event | None = None) -> int:
    """Start the demo described by parsed ``args``; block until Ctrl-C (or ``stop`` is set)."""
    if args.obstacles < 0:
        print("hqp demo: --obstacles must be >= 0", file=sys.stderr)
        return 2
    if not 1.0 <= args.rate <= 2000.0:
        print(f"hqp demo: --rate must be between 1 and 2000 Hz, got {args.rate:g}", file=sys.stderr)
        return 2
    from hqp.demos import build_app

    if args.stack is not None:
        from hqp.stacks import StackFileError, load_stack

        try:
            load_stack(args.stack)  # fail before starting a server, naming file and key
        except StackFileError as error:
            print(f"hqp demo: {error}", file=sys.stderr)
            return 2
    server = start_server(args.host, args.port)
    app = None
    try:
        app = build_app(
            args.scene, server, rate=args.rate, obstacles=args.obstacles,
            backend=args.backend, animate=args.animate or args.measure is not None,
            light_rendering=not args.full_rendering, stack=args.stack,
        )  # fmt: skip
        if threading.current_thread() is threading.main_thread():
            # Before saying where it runs: Ctrl-C works from here on, even in a
            # process started with SIGINT ignored (see _wait).
            signal.signal(signal.SIGINT, signal.default_int_handler)
        url_host = "127.0.0.1" if args.host in ("0.0.0.0", "") else args.host
        print(
            f"hqp demo '{app.scene.name}' running at http://{url_host}:{server.get_port()}/",
            flush=True,
        )
        if args.host not in ("127.0.0.1", "localhost", "::1"):
            print(f"  listening on {args.host}: other machines can connect", flush=True)
        stop = stop or threading.Event()
        if args.measure is not None:
            stop.wait(1.0)
            app.stats.reset()
            stop.wait(args.measure)
            print(f"measured ({args.scene}, {len(app.obstacles)} obstacles): "
                  f"{app.snapshot().describe()}", flush=True)  # fmt: skip
            return 0
        print("  press Ctrl-C to stop", flush=True)
        _wait(stop)
        return 0
    except KeyboardInterrupt:
        return 0
    finally:
        if app is not None:
            app.stop()
        server.stop()
        print("hqp demo stopped", flush=True)


def _wait(stop: threading.Event) -> None:
    """Sleep until ``stop`` is set, SIGTERM arrives or Ctrl-C (KeyboardInterrupt) is pressed."""
    previous = None
    if threading.current_thread() is threading.main_thread():
        previous = (
            signal.signal(signal.SIGTERM, lambda *_: stop.set()),
            # A process started with SIGINT ignored (from a background job, or by a
            # parent that ignores it) would not stop on Ctrl-C: Python then installs
            # no KeyboardInterrupt handler.
            signal.signal(signal.SIGINT, signal.default_int_handler),
        )
    try:
        while not stop.wait(0.5):
            pass
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous[0])
            signal.signal(signal.SIGINT, previous[1])
