"""Real-browser test harness for viser apps: Chromium + Playwright + a live ViserServer.

Everything here is plain functions so tests (and the demo's tests) can import them:

    from viser_harness import open_viser, set_camera, drag, ...

(tests/e2e/conftest.py puts this directory on ``sys.path``.)

The pieces:

* ``start_viser_server``: an in-process ``viser.ViserServer`` on 127.0.0.1 and a free port.
* ``open_viser``: load the page and wait until it is *ready*: the websocket is connected,
  the client has reported its camera (viser only registers a client after its first
  camera message, which the canvas sends once the three.js camera exists), the WebGL
  canvas has its final size, the requested scene nodes are mounted, and two animation
  frames have been drawn since.
* ``set_camera``: pose the client's camera from the server (``client.camera``) and wait
  until the browser echoes that pose back, then return a ``PinholeCamera``.
* ``PinholeCamera``: viser's camera model (OpenCV convention, vertical FOV, square pixels,
  principal point at the canvas centre) to project world points to page pixels and to
  cast pixel rays back into the world.
* ``drag``: press / move in steps / release with the real mouse.
* ``save_screenshot``: write a PNG under ``<repo>/test-artifacts/`` (git-ignored).
"""

from __future__ import annotations

import socket
import threading
import time
import urllib.request
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    import viser
    from playwright.sync_api import Page

CHROMIUM_PATH = Path("/usr/bin/chromium")
INSTALL_HINT = "run `bash .ci/install-browser` (installs Debian's chromium via apt-get)"

# Headless Chromium on a GPU-less, network-less machine:
# * --no-sandbox: we run as root in a container.
# * --disable-gpu --use-gl=swiftshader --enable-unsafe-swiftshader: WebGL through the
#   SwiftShader software rasteriser (without the last flag Chromium refuses WebGL).
# * --disable-background-networking --disable-component-update --disable-sync: stop
#   Chromium phoning home; on a closed network those connection attempts get refused and
#   stall start-up / spam errors.
CHROMIUM_ARGS: tuple[str, ...] = (
    "--no-sandbox",
    "--disable-gpu",
    "--use-gl=swiftshader",
    "--enable-unsafe-swiftshader",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
)

VIEWPORT = {"width": 1280, "height": 800}
REPO_ROOT = Path(__file__).resolve().parents[2]
ARTIFACTS_DIR = REPO_ROOT / "test-artifacts"


# --------------------------------------------------------------------------------------
# Generic waiting
# --------------------------------------------------------------------------------------


def wait_until(
    predicate: Callable[[], Any],
    timeout: float,
    message: str | Callable[[], str],
    interval: float = 0.02,
) -> Any:
    """Poll ``predicate`` until it returns something truthy; fail with ``message``."""
    deadline = time.monotonic() + timeout
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() > deadline:
            text = message() if callable(message) else message
            raise AssertionError(f"timed out after {timeout:.1f}s: {text}")
        time.sleep(interval)


class EventLog:
    """Thread-safe record of callback events, with blocking waits.

    Register ``log.record`` (or a wrapper) as a viser callback, then ``log.wait_for(...)``.
    """

    def __init__(self) -> None:
        self._events: list[Any] = []
        self._cond = threading.Condition()

    def record(self, event: Any) -> None:
        with self._cond:
            self._events.append(event)
            self._cond.notify_all()

    @property
    def events(self) -> list[Any]:
        with self._cond:
            return list(self._events)

    def wait_for(
        self, predicate: Callable[[Any], bool], timeout: float = 5.0, what: str = "event"
    ) -> Any:
        """Block until an event satisfying ``predicate`` was recorded; return it."""
        deadline = time.monotonic() + timeout
        with self._cond:
            while True:
                for event in self._events:
                    if predicate(event):
                        return event
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    raise AssertionError(
                        f"timed out after {timeout:.1f}s waiting for {what}; "
                        f"got {len(self._events)} other event(s): {self._events[-5:]!r}"
                    )
                self._cond.wait(remaining)


# --------------------------------------------------------------------------------------
# Server
# --------------------------------------------------------------------------------------


def free_port() -> int:
    """A TCP port on 127.0.0.1 that was free a moment ago."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


def start_viser_server(attempts: int = 3) -> viser.ViserServer:
    """Start a quiet ``ViserServer`` bound to loopback only, on a free port."""
    import viser

    last_error: OSError | None = None
    for _ in range(attempts):
        try:
            server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
        except OSError as error:  # port grabbed between free_port() and bind
            last_error = error
            continue
        port = server.get_port()
        message = f"viser server never answered HTTP on 127.0.0.1:{port}"
        wait_until(lambda port=port: _port_open(port), 5.0, message)
        return server
    raise RuntimeError(f"could not start a viser server: {last_error}")


def _port_open(port: int) -> bool:
    # A real HTTP request: a bare TCP connect makes viser's websocket layer log a
    # "did not receive a valid HTTP request" traceback.
    try:
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=1.0) as response:
            return response.status == 200
    except OSError:
        return False


def server_url(server: viser.ViserServer) -> str:
    return f"http://127.0.0.1:{server.get_port()}/"


# --------------------------------------------------------------------------------------
# Page readiness
# --------------------------------------------------------------------------------------

# The WebGL canvas: viser also mounts a 2D overlay canvas whose drawing buffer is 0x0.
_JS_CANVAS_STATE = """() => {
  const canvases = Array.from(document.querySelectorAll('canvas'))
    .filter(c => c.width > 0 && c.height > 0);
  if (canvases.length === 0) return null;
  let best = canvases[0], bestArea = 0;
  for (const c of canvases) {
    const r = c.getBoundingClientRect();
    if (r.width * r.height > bestArea) { best = c; bestArea = r.width * r.height; }
  }
  const r = best.getBoundingClientRect();
  return {x: r.x, y: r.y, width: r.width, height: r.height,
          bufferWidth: best.width, bufferHeight: best.height,
          connecting: document.body.innerText.includes('Connecting...')};
}"""

# viser's client exposes its scene graph on window.__viserMutable for e2e tests (the same
# hook viser's own Playwright suite uses). nodeRefFromName maps node names to Object3Ds.
_JS_MISSING_NODES = """(names) => {
  const m = window.__viserMutable;
  if (!m || !m.nodeRefFromName) return names;
  return names.filter(n => m.nodeRefFromName[n] == null);
}"""

_JS_TWO_FRAMES = """() => new Promise(resolve =>
  requestAnimationFrame(() => requestAnimationFrame(() => resolve(true))))"""


@dataclass(frozen=True)
class CanvasBox:
    """The WebGL canvas's rectangle in page (CSS) pixels."""

    x: float
    y: float
    width: float
    height: float


def canvas_box(page: Page) -> CanvasBox:
    state = page.evaluate(_JS_CANVAS_STATE)
    assert state is not None, "no WebGL canvas with a non-empty drawing buffer in the page"
    return CanvasBox(state["x"], state["y"], state["width"], state["height"])


def wait_for_frames(page: Page) -> None:
    """Wait until the browser has produced two more animation frames."""
    page.evaluate(_JS_TWO_FRAMES)


def wait_for_scene_nodes(page: Page, names: Iterable[str], timeout: float = 10.0) -> None:
    """Wait until every named scene node is mounted in the client's three.js graph."""
    names = list(names)
    if not names:
        return
    try:
        page.wait_for_function(
            "(names) => { const m = window.__viserMutable;"
            " return !!(m && m.nodeRefFromName &&"
            " names.every(n => m.nodeRefFromName[n] != null)); }",
            arg=names,
            timeout=timeout * 1000,
        )
    except Exception as error:
        missing = page.evaluate(_JS_MISSING_NODES, names)
        raise AssertionError(
            f"scene nodes never mounted in the browser: {missing} "
            "(window.__viserMutable.nodeRefFromName; did the viser client change?)"
        ) from error
    wait_for_frames(page)


def wait_for_client(server: viser.ViserServer, timeout: float = 15.0) -> viser.ClientHandle:
    """The (single) connected client; viser registers it on its first camera message."""
    clients = wait_until(
        lambda: server.get_clients(), timeout, "no viser client connected to the server"
    )
    assert len(clients) == 1, f"expected exactly one browser client, got {len(clients)}"
    return next(iter(clients.values()))


def open_viser(
    page: Page,
    server: viser.ViserServer,
    nodes: Sequence[str] = (),
    timeout: float = 20.0,
) -> viser.ClientHandle:
    """Load the viser page and wait until it is connected and has rendered its scene.

    Ready means, in order:
      1. the WebGL canvas exists with a non-empty drawing buffer;
      2. the server has registered the browser as a client, i.e. the websocket is open
         and the client sent its first camera message (so the three.js camera exists);
      3. the camera the client reported matches the canvas size (layout settled);
      4. the named scene nodes are mounted in the three.js graph;
      5. two further animation frames were drawn.
    Returns the server-side ``ClientHandle`` of this page.
    """
    page.goto(server_url(server), wait_until="domcontentloaded")
    page.wait_for_function(f"({_JS_CANVAS_STATE})() !== null", timeout=timeout * 1000, polling=50)
    client = wait_for_client(server, timeout)
    page.wait_for_function(
        "() => !document.body.innerText.includes('Connecting...')", timeout=timeout * 1000
    )

    def layout_settled() -> bool:
        box = canvas_box(page)
        cam = client.camera
        return round(box.width) == cam.image_width and round(box.height) == cam.image_height

    wait_until(
        layout_settled,
        timeout,
        lambda: (
            f"camera image size {client.camera.image_width}x{client.camera.image_height}"
            f" never matched the canvas {canvas_box(page)}"
        ),
    )
    wait_for_scene_nodes(page, nodes, timeout)
    wait_for_frames(page)
    return client


# --------------------------------------------------------------------------------------
# Camera and projection
# --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class PinholeCamera:
    """viser's perspective camera as a pinhole model, in page pixels.

    viser reports ``client.camera.wxyz``/``position`` as ``R_world_camera``/``t`` in the
    OpenCV convention (camera +x right, +y down, +z forward), ``fov`` as the *vertical*
    field of view in radians (three.js' PerspectiveCamera.fov, default 75 deg) and the
    canvas size in CSS pixels. Pixels are square and the principal point is the canvas
    centre, so the focal length is ``f = (H / 2) / tan(fov / 2)``.
    """

    rotation: np.ndarray  # R_world_camera, 3x3
    position: np.ndarray  # camera centre in world coordinates
    fov: float  # vertical field of view, radians
    width: float  # canvas width, CSS px
    height: float  # canvas height, CSS px
    offset_x: float = 0.0  # canvas top-left in the page, CSS px
    offset_y: float = 0.0

    @classmethod
    def from_client(cls, client: viser.ClientHandle, box: CanvasBox) -> PinholeCamera:
        import viser.transforms as vtf

        cam = client.camera
        return cls(
            rotation=vtf.SO3(np.asarray(cam.wxyz, dtype=float)).as_matrix(),
            position=np.array(cam.position, dtype=float),
            fov=float(cam.fov),
            width=box.width,
            height=box.height,
            offset_x=box.x,
            offset_y=box.y,
        )

    @property
    def focal(self) -> float:
        return (self.height / 2.0) / np.tan(self.fov / 2.0)

    def to_camera_frame(self, point: Sequence[float]) -> np.ndarray:
        return self.rotation.T @ (np.asarray(point, dtype=float) - self.position)

    def project(self, point: Sequence[float]) -> tuple[float, float]:
        """World point -> page pixel (what ``page.mouse.move`` takes)."""
        x, y, z = self.to_camera_frame(point)
        assert z > 0, f"point {point} is behind the camera"
        return (
            self.offset_x + self.width / 2.0 + self.focal * x / z,
            self.offset_y + self.height / 2.0 + self.focal * y / z,
        )

    def ray(self, pixel: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
        """Page pixel -> (origin, unit direction) of the viewing ray in world coordinates."""
        u = (pixel[0] - self.offset_x - self.width / 2.0) / self.focal
        v = (pixel[1] - self.offset_y - self.height / 2.0) / self.focal
        direction = self.rotation @ np.array([u, v, 1.0])
        return self.position.copy(), direction / np.linalg.norm(direction)

    def screen_direction(self, point: Sequence[float], world_dir: Sequence[float]) -> np.ndarray:
        """Unit pixel-space direction in which ``world_dir`` appears at ``point``."""
        p0 = np.array(self.project(point))
        p1 = np.array(self.project(np.asarray(point) + 1e-3 * np.asarray(world_dir)))
        d = p1 - p0
        return d / np.linalg.norm(d)


def set_camera(
    page: Page,
    client: viser.ClientHandle,
    position: Sequence[float],
    look_at: Sequence[float],
    up: Sequence[float] = (0.0, 0.0, 1.0),
    fov_deg: float | None = None,
    timeout: float = 10.0,
    tol: float = 1e-3,
) -> PinholeCamera:
    """Pose the browser's camera from the server and wait until the browser confirms it.

    The setters on ``client.camera`` update the server-side state at once; the browser
    then moves its camera and reports back. Only a report that arrives after the set and
    matches the request counts, so a stale report in flight cannot fool us.
    """
    reports: list[tuple[float, np.ndarray, np.ndarray, np.ndarray, float]] = []
    lock = threading.Lock()

    def on_camera(cam: Any) -> None:
        with lock:
            reports.append(
                (
                    time.monotonic(),
                    np.array(cam.position, dtype=float),
                    np.array(cam.look_at, dtype=float),
                    np.array(cam.up_direction, dtype=float),
                    float(cam.fov),
                )
            )

    client.camera.on_update(on_camera)
    want_pos = np.asarray(position, dtype=float)
    want_look = np.asarray(look_at, dtype=float)
    want_up = np.asarray(up, dtype=float) / np.linalg.norm(up)
    want_fov = None if fov_deg is None else np.deg2rad(fov_deg)
    try:
        t_set = time.monotonic()
        client.camera.up_direction = tuple(want_up)
        client.camera.position = tuple(want_pos)
        client.camera.look_at = tuple(want_look)
        if want_fov is not None:
            client.camera.fov = float(want_fov)

        def confirmed() -> bool:
            with lock:
                for t, pos, look, up_, fov in reports:
                    if t < t_set:
                        continue
                    up_n = up_ / max(np.linalg.norm(up_), 1e-12)
                    if (
                        np.allclose(pos, want_pos, atol=tol)
                        and np.allclose(look, want_look, atol=tol)
                        and np.allclose(up_n, want_up, atol=1e-2)
                        and (want_fov is None or abs(fov - want_fov) < 1e-4)
                    ):
                        return True
            return False

        wait_until(
            confirmed,
            timeout,
            lambda: (
                f"browser never confirmed camera pos={want_pos} look_at={want_look}; "
                f"last reports: {reports[-3:]}"
            ),
        )
    finally:
        client.camera._state.camera_cb.remove(on_camera)  # no public remove in viser 1.1.1
    wait_for_frames(page)
    return PinholeCamera.from_client(client, canvas_box(page))


# --------------------------------------------------------------------------------------
# Where to press on a transform-controls gizmo
# --------------------------------------------------------------------------------------

# viser's transform controls are drei's PivotControls. Their pickable parts, in the
# gizmo's local frame and in units of the gizmo `scale` (with fixed=False, the default):
#   * translation arrow i: invisible hit cylinder along axis i from 0 to 1, radius 0.07
#     (the visible cone is the last 0.2);
#   * rotation arc about axis k: quarter circle of radius 0.65 in the other two axes'
#     plane, picked within ~4x line_width pixels;
#   * plane slider normal to axis k: a 0.225 x 0.225 square centred at
#     (1.7/7, 1.7/7) along the plane's two axes: XY (a, a, 0), ZX (a, 0, a), YZ (0, a, a).
GIZMO_ARROW_GRAB = 0.85  # between the rotation arcs (0.65) and the tip (1.0)
GIZMO_ARROW_RADIUS = 0.07  # hit cylinder: 1.4 x the cone radius scale/20
GIZMO_PLANE_CENTRE = 1.7 / 7.0
_AXIS_INDEX = {"x": 0, "y": 1, "z": 2}


def _gizmo_rotation(wxyz: Sequence[float]) -> np.ndarray:
    import viser.transforms as vtf

    return vtf.SO3(np.asarray(wxyz, dtype=float)).as_matrix()


def gizmo_axis(wxyz: Sequence[float], axis: str) -> np.ndarray:
    """World direction of a gizmo's local ``axis`` ("x", "y" or "z")."""
    return _gizmo_rotation(wxyz)[:, _AXIS_INDEX[axis]]


def gizmo_arrow_point(
    position: Sequence[float],
    wxyz: Sequence[float],
    axis: str,
    scale: float,
    along: float = GIZMO_ARROW_GRAB,
) -> np.ndarray:
    """World point on the translation arrow of ``axis``, ``along`` x scale from the centre."""
    return np.asarray(position, dtype=float) + along * scale * gizmo_axis(wxyz, axis)


def gizmo_plane_point(
    position: Sequence[float], wxyz: Sequence[float], plane: str, scale: float
) -> np.ndarray:
    """World centre of the plane slider ``plane`` ("xy", "yz" or "zx"/"xz")."""
    assert len(plane) == 2 and set(plane) <= set("xyz") and plane[0] != plane[1], plane
    rotation = _gizmo_rotation(wxyz)
    offset = sum(rotation[:, _AXIS_INDEX[a]] for a in plane)
    return np.asarray(position, dtype=float) + GIZMO_PLANE_CENTRE * scale * offset


def gizmo_arrow_hit(
    camera: PinholeCamera,
    pixel: Sequence[float],
    position: Sequence[float],
    axis_dir: Sequence[float],
    scale: float,
) -> np.ndarray:
    """Where the press ray at ``pixel`` enters an arrow's hit cylinder (radius 0.07 scale).

    PivotControls measures an arrow drag from this surface point, not from the axis, so
    use it as the line point when predicting the drag (``closest_point_parameter``).
    """
    origin, direction = camera.ray(pixel)
    centre = np.asarray(position, dtype=float)
    axis = np.asarray(axis_dir, dtype=float) / np.linalg.norm(axis_dir)

    def perpendicular(v: np.ndarray) -> np.ndarray:
        return v - (v @ axis) * axis

    w, d = perpendicular(origin - centre), perpendicular(direction)
    a, b, c = d @ d, 2.0 * (w @ d), w @ w - (GIZMO_ARROW_RADIUS * scale) ** 2
    disc = b * b - 4.0 * a * c
    assert a > 1e-12 and disc >= 0.0, f"pixel {pixel} misses the arrow's hit cylinder"
    return origin + (-b - np.sqrt(disc)) / (2.0 * a) * direction


# --------------------------------------------------------------------------------------
# Geometry for expected drag results
# --------------------------------------------------------------------------------------


def closest_point_parameter(
    line_point: np.ndarray, line_dir: np.ndarray, ray_origin: np.ndarray, ray_dir: np.ndarray
) -> float:
    """Parameter ``s`` of the point on ``line_point + s*line_dir`` closest to the ray."""
    d1 = line_dir / np.linalg.norm(line_dir)
    d2 = ray_dir / np.linalg.norm(ray_dir)
    w0 = line_point - ray_origin
    b = d1 @ d2
    denom = 1.0 - b * b
    assert denom > 1e-9, "line is parallel to the viewing ray"
    return float((b * (d2 @ w0) - (d1 @ w0)) / denom)


def ray_plane_intersection(
    plane_point: np.ndarray, plane_normal: np.ndarray, ray_origin: np.ndarray, ray_dir: np.ndarray
) -> np.ndarray:
    denom = float(plane_normal @ ray_dir)
    assert abs(denom) > 1e-9, "viewing ray is parallel to the plane"
    s = float(plane_normal @ (plane_point - ray_origin)) / denom
    return ray_origin + s * ray_dir


# --------------------------------------------------------------------------------------
# Mouse
# --------------------------------------------------------------------------------------


def drag(
    page: Page,
    start: Sequence[float],
    end: Sequence[float],
    steps: int = 20,
    settle_ms: int = 50,
) -> None:
    """Real left-button mouse drag: hover, press, move in ``steps``, release."""
    page.mouse.move(float(start[0]), float(start[1]))
    wait_for_frames(page)  # let three.js see the hover before the press
    page.mouse.down()
    page.mouse.move(float(end[0]), float(end[1]), steps=steps)
    page.wait_for_timeout(settle_ms)
    page.mouse.up()


# Console "errors" the viser 1.1.1 client emits in normal use; not failures.
BENIGN_CONSOLE_ERRORS: tuple[str, ...] = (
    # Chrome intervention: viser's drag layer calls preventDefault() in a passive
    # listener during scene-node drags (on_drag).
    "Unable to preventDefault inside passive event listener invocation.",
    # The client logs this when an update reaches a component the server has just
    # removed (a scene switch, a plot rebuilt for a new axis range) and drops it.
    "Tried to update non-existent component",
)


def assert_no_page_errors(page: Page, allowed: Sequence[str] = BENIGN_CONSOLE_ERRORS) -> None:
    """Fail if the page logged console errors or threw uncaught exceptions.

    Messages containing one of ``allowed`` are ignored. Needs the ``page`` fixture from
    tests/e2e/conftest.py, which collects the messages.
    """
    errors = [
        text
        for text in getattr(page, "console_errors", [])
        if not any(benign in text for benign in allowed)
    ]
    assert not errors, f"the page reported {len(errors)} JavaScript error(s): {errors}"


# --------------------------------------------------------------------------------------
# Artifacts
# --------------------------------------------------------------------------------------


def save_screenshot(page: Page, name: str) -> Path:
    """Save a PNG of the page to ``<repo>/test-artifacts/<name>.png`` and return the path.

    ``/`` in ``name`` makes sub-folders; other unusual characters become ``_``.
    """
    parts = [
        "".join(ch if ch.isalnum() or ch in "-_." else "_" for ch in part)
        for part in name.split("/")
        if part
    ]
    path = ARTIFACTS_DIR.joinpath(*parts[:-1], f"{parts[-1]}.png")
    path.parent.mkdir(parents=True, exist_ok=True)
    page.screenshot(path=str(path))
    return path
