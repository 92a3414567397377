"""Control ticks beside Pink and PlaCo, and how a tick's cost grows with levels and obstacles.

Run: ``python benchmarks/bench_control_tick.py [--ticks N] [--quick] [--plot PNG] [--markdown]
[--backends] [--placo-venv DIR | --no-placo]`` (about 2 minutes with the default 2000 ticks).

A tick is the whole loop body: ``hqp.control.Controller.step(q)`` (one kinematics
pass, distances, every level's rows, the cascade, ``q ⊕ v dt``), the target
moving on a small circle so that the work changes from tick to tick. Scenes:

1. Panda, strict 4 levels: joint limits / 3 sphere obstacles / end-effector pose /
   posture, with the compiled kernel (``kernel="compiled"``) and the numpy
   reference (``kernel="python"``); the 3-level variant without obstacles; beside
   Pink's ``solve_ik`` (frame task + posture task, configuration limits; solvers
   DAQP and ProxQP) and PlaCo's ``KinematicsSolver`` (frame task + joints task,
   joint and velocity limits) on the same Panda model. The issue-8 balls start inside
   the arm's safety distance, so the pose task is best effort behind the obstacle
   limit there; a variant with 3 balls clear of the arm tracks the target. The
   tables give the tracking error beside the times, so that like work is compared.
2. Humanoid (G1, floating base), 5 levels: joint limits / support polygon / feet /
   hand / posture.
3. A 100-link planar chain, 5 levels: joint limits / tip position (tracking) /
   mid-chain point / tip orientation / posture.
4. Cost against the number of levels (1–8 levels of point tasks on a 24-link planar
   chain, the same 8 tasks split over more and more levels) and against the number
   of sphere obstacles (0–16 clear of the arm, the Panda 4-level stack), compiled
   kernel; with a linear fit and the marginal cost per level or sphere.
5. With ``--backends``, the Panda 4-level tick with every other backend (the
   projector methods treat limits and obstacles heuristically, see docs/theory.md).
6. Where the Panda 4-level compiled tick goes: kinematics, rows (distances
   included) and the solve, each timed alone at the configurations the tick visits.

PlaCo pins its own Pinocchio, so it runs in a virtual environment of its own
(``--placo-venv``, created and filled with ``pip install placo`` on first use) through
``benchmarks/placo_tick.py``, which sends its tick times back as JSON. If it cannot
be installed the run says why and goes on.

The machine these run on is shared and noisy: every scene is kept alive for the whole
run and the ticks are taken in ``--rounds`` interleaved rounds (each scene a slice
per round), so that a load change hits all scenes alike; compare the ratios measured
in the same run, not the microseconds. Medians and 95th percentiles per tick.
"""

from __future__ import annotations

import argparse
import datetime
import gc
import json
import os
import platform
import subprocess
import sys
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

import numpy as np
import pinocchio as pin
from _timing import summary, table
from threadpoolctl import threadpool_limits

import hqp
from hqp import control, robots
from hqp import tasks as T

HERE = Path(__file__).resolve().parent
DT = 0.01
#: Warm-up ticks of every scene before it is timed.
WARMUP = 100
#: The end-effector circle: radius (m) and period (ticks).
RADIUS, PERIOD = 0.08, 400
#: Where the three headline balls sit relative to their link's capsule centre (m).
OFFSET = np.array([0.12, 0.0, 0.05])
#: Sweep points.
LEVEL_COUNTS = (1, 2, 3, 4, 5, 6, 7, 8)
OBSTACLE_COUNTS = (0, 1, 2, 4, 8, 16)
#: The issue-8 targets.
TARGET_PINK_RATIO = 1.0
#: The headline ratio's paired measurement: blocks of ticks, hqp and Pink back to back.
PAIRED_BLOCKS = 30
PAIRED_TICKS = 100
TARGET_PLACO_RATIO = 3.0
TARGET_HUMANOID_US = 500.0
TARGET_CHAIN_US = 2000.0
PLACO_SPEC = "placo==0.10.2"


def _circle(centre: np.ndarray, k: int, radius: float = RADIUS) -> np.ndarray:
    a = 2 * np.pi * k / PERIOD
    return centre + radius * np.array([0.0, np.cos(a) - 1.0, np.sin(a)])


def _planar_circle(centre: np.ndarray, k: int, radius: float) -> np.ndarray:
    a = 2 * np.pi * k / PERIOD
    return centre + radius * np.array([np.cos(a) - 1.0, np.sin(a), 0.0])


# --------------------------------------------------------------------------- scenes
@dataclass
class Scene:
    """One controller kept alive for the run: ``prepare(k)`` untimed, ``step()`` timed."""

    label: str
    prepare: Callable[[int], None]
    step: Callable[[], None]
    error: Callable[[], float] | None = None
    blas_one_thread: bool = False
    times: list[float] = field(default_factory=list)
    errors: list[float] = field(default_factory=list)
    k: int = -WARMUP

    def __post_init__(self) -> None:
        self.run(WARMUP, timed=False)

    def run(self, n: int, *, timed: bool = True) -> None:
        limit = threadpool_limits(1, user_api="blas") if self.blas_one_thread else None
        try:
            for _ in range(n):
                self.prepare(self.k)
                t0 = time.perf_counter()
                self.step()
                t1 = time.perf_counter()
                self.k += 1
                if timed:
                    self.times.append(t1 - t0)
                    if self.error is not None and self.k % 20 == 0:
                        self.errors.append(self.error())
        finally:
            if limit is not None:
                limit.restore_original_limits()

    @property
    def median_us(self) -> float:
        return summary(np.asarray(self.times))[0]


def paired_ratio(a: Scene, b: Scene, *, blocks: int, ticks: int) -> tuple[float, float, float]:
    """``(median, q1, q3)`` over ``blocks`` of ``median(a) / median(b)``, the two run back to back.

    Each block runs ``ticks`` of one scene, then ``ticks`` of the other (which goes
    first alternates), so both meet the machine in the same state: on a shared
    machine whose speed changes by tens of percent from one second to the next,
    the ratio of one run's medians depends on when each scene happened to run.
    The samples (times and tracking errors) are not added to the scenes' own.
    """
    ratios = []
    for k in range(blocks):
        medians = {}
        for scene in (a, b) if k % 2 == 0 else (b, a):
            start, errors = len(scene.times), len(scene.errors)
            scene.run(ticks)
            medians[id(scene)] = float(np.median(scene.times[start:]))
            del scene.times[start:], scene.errors[errors:]
        ratios.append(medians[id(a)] / medians[id(b)])
    q1, median, q3 = np.percentile(ratios, [25, 50, 75])
    return float(median), float(q1), float(q3)


def _panda_balls(state: robots.RobotState, n: int, *, headline: bool = True) -> list[robots.Sphere]:
    """``n`` balls: the 3 of the issue-8 scene first, then more around the arm, clear of it.

    The issue-8 balls start inside the arm's safety distance (one 5 cm deep), so the
    obstacle limit pushes the arm out and holds it there: the pose task behind it is
    best effort. ``headline=False``: only balls clear of the arm (≥ 4 cm at ``q0``).
    """
    balls = [
        robots.Sphere(0.05, position=state.geometry_placement(g).translation + OFFSET, name=f"b{i}")
        for i, g in enumerate(("panda_link3_0", "panda_link5_0", "panda_link7_0"))
    ][: n if headline else 0]
    links = ("panda_link2_0", "panda_link4_0", "panda_link6_0", "panda_hand_0")
    links += ("panda_link3_0", "panda_link5_0", "panda_link7_0", "panda_link1_0")
    i = 3
    while len(balls) < n:
        centre = state.geometry_placement(links[(i - 3) % len(links)]).translation
        a = 2.39996 * i  # the golden angle: directions spread evenly around the arm
        reach = 0.2
        while True:
            p = centre + np.array([reach * np.cos(a), reach * np.sin(a), 0.04 * (-1) ** i])
            ball = robots.Sphere(0.04, position=p, name=f"b{i}")
            pairs = state.distances([ball], max_distance=0.2)
            if not pairs or min(pair.distance for pair in pairs) >= 0.04 or reach > 0.4:
                break
            reach += 0.02
        balls.append(ball)
        i += 1
    return balls


def panda_scene(
    label: str,
    *,
    kernel: str = "compiled",
    obstacles: int | None,
    headline: bool = True,
    backend: str = "hqp",
) -> Scene:
    """Limits / ``obstacles`` spheres / pose / posture (``None``: no obstacle level)."""
    r = robots.load("panda")
    state = r.state(r.q0)
    home = state.placement(r.ee_frame)
    ee = T.FrameTask(r.ee_frame, home, gain=5.0, name="ee")
    levels: list = [T.JointLimit(r)]
    if obstacles is not None:
        balls = _panda_balls(state, obstacles, headline=headline)
        levels.append(T.ObstacleLimit(balls, d_safe=0.03, d_influence=0.2))
    levels += [ee, T.PostureTask(r, r.q0, gain=0.5)]
    options = {"kernel": kernel} if backend == "hqp" else {}
    ctrl = control.Controller(r, T.Stack(levels), dt=DT, backend=backend, **options)
    box = {"q": r.q0.copy(), "target": home}

    def prepare(k: int) -> None:
        box["target"] = pin.SE3(home.rotation, _circle(home.translation, k))
        ee.set_target(box["target"])

    def step() -> None:
        box["q"] = ctrl.step(box["q"]).q

    def error() -> float:
        return float(np.linalg.norm(r.state(box["q"]).position(r.ee_frame) - _target(box)))

    scene = Scene(label, prepare, step, error)
    scene.controller = ctrl  # type: ignore[attr-defined]  # for the row counts
    scene.q = lambda: box["q"]  # type: ignore[attr-defined]
    return scene


def _target(box: dict) -> np.ndarray:
    return box["target"].translation


def pink_scene(label: str, *, solver: str) -> Scene:
    """Pink's ``solve_ik``: frame task + posture task, configuration and velocity limits."""
    import pink
    from pink.tasks import FrameTask, PostureTask

    r = robots.load("panda")
    model = r.model
    data = model.createData()
    home = r.state(r.q0).placement(r.ee_frame)
    # Pink's gain is the fraction of the error corrected per step: hqp's 5/s times dt.
    ee = FrameTask(r.ee_frame, position_cost=1.0, orientation_cost=1.0, gain=5.0 * DT)
    posture = PostureTask(cost=1e-3)
    posture.set_target(r.q0)
    box = {"q": r.q0.copy(), "target": home}

    def prepare(k: int) -> None:
        box["target"] = pin.SE3(home.rotation, _circle(home.translation, k))
        ee.set_target(box["target"])

    def step() -> None:
        configuration = pink.Configuration(model, data, box["q"])
        v = pink.solve_ik(configuration, [ee, posture], DT, solver=solver)
        box["q"] = pin.integrate(model, box["q"], v * DT)

    def error() -> float:
        d = model.createData()
        pin.framesForwardKinematics(model, d, box["q"])
        p = d.oMf[model.getFrameId(r.ee_frame)].translation
        return float(np.linalg.norm(p - _target(box)))

    # Pink's numpy work is small: one BLAS thread, as hqp's own solve, spares it BLAS waits.
    return Scene(label, prepare, step, error, blas_one_thread=True)


def humanoid_scene(label: str, *, kernel: str) -> Scene:
    """G1: limits / support polygon / feet / hand (position, on a circle) / posture."""
    r = robots.load("g1")
    state = r.state(r.q0)
    feet = [T.FrameTask(f, state.placement(f), gain=5.0, name=f) for f in r.foot_frames]
    support = T.SupportPolygonLimit.from_state(state, margin=0.03)
    hand_home = state.position(r.hand_frames[0])
    hand = T.FrameTask(r.hand_frames[0], hand_home, mode="position", gain=2.0, name="hand")
    stack = T.Stack([T.JointLimit(r), support, feet, hand, T.PostureTask(r, r.q0, gain=1.0)])
    ctrl = control.Controller(r, stack, dt=DT, kernel=kernel)
    box = {"q": r.q0.copy(), "target": hand_home}

    def prepare(k: int) -> None:
        box["target"] = _circle(hand_home + np.array([0.1, 0.0, 0.0]), k, radius=0.15)
        hand.set_target(box["target"])

    def step() -> None:
        box["q"] = ctrl.step(box["q"]).q

    def error() -> float:
        return float(np.linalg.norm(r.state(box["q"]).position(r.hand_frames[0]) - box["target"]))

    scene = Scene(label, prepare, step, error)
    scene.q = lambda: box["q"]  # type: ignore[attr-defined]
    return scene


def chain_scene(label: str, *, kernel: str, n: int = 100) -> Scene:
    """``n`` links: limits / tip x-y (tracking) / mid-chain point x-y / tip angle / posture."""
    r = robots.load("planar", n=n, link_length=2.0 / n, q0=np.full(n, 3.0 / n))
    state = r.state(r.q0)
    xy = [True, True, False]
    tip_home = state.position("ee")
    mid = f"link{n // 2 + 1}"
    tip = T.FrameTask("ee", tip_home, mode="position", mask=xy, gain=5.0, name="tip")
    point = T.FrameTask(mid, state.position(mid), mode="position", mask=xy, gain=5.0, name="mid")
    angle = T.FrameTask(
        "ee", state.placement("ee"), mode="orientation", mask=[False, False, True], name="angle"
    )
    stack = T.Stack([T.JointLimit(r), tip, point, angle, T.PostureTask(r, r.q0, gain=0.5)])
    ctrl = control.Controller(r, stack, dt=DT, kernel=kernel)
    box = {"q": r.q0.copy(), "target": tip_home}

    def prepare(k: int) -> None:
        box["target"] = _planar_circle(tip_home, k, radius=0.1)
        tip.set_target(box["target"])

    def step() -> None:
        box["q"] = ctrl.step(box["q"]).q

    def error() -> float:
        return float(np.linalg.norm((r.state(box["q"]).position("ee") - box["target"])[:2]))

    return Scene(label, prepare, step, error)


#: The levels sweep: a 24-link planar chain and 8 point tasks (16 rows) along it.
SWEEP_LINKS = 24
SWEEP_FRAMES = (*(f"link{i}" for i in range(4, SWEEP_LINKS, 3)), "ee")


def levels_scene(label: str, *, levels: int) -> Scene:
    """The 8 point tasks of :data:`SWEEP_FRAMES` split over ``levels`` levels (compiled)."""
    n = SWEEP_LINKS
    r = robots.load("planar", n=n, link_length=0.1, q0=np.full(n, 0.15))
    state = r.state(r.q0)
    homes = [state.position(f) for f in SWEEP_FRAMES]
    point_tasks = [
        T.FrameTask(f, p, mode="position", mask=[True, True, False], gain=5.0, name=f)
        for f, p in zip(SWEEP_FRAMES, homes, strict=True)
    ]
    groups = [list(g) for g in np.array_split(np.array(point_tasks, dtype=object), levels)]
    ctrl = control.Controller(r, T.Stack(groups), dt=DT, kernel="compiled")
    box = {"q": r.q0.copy()}

    def prepare(k: int) -> None:
        for task, p in zip(point_tasks, homes, strict=True):
            task.set_target(_planar_circle(p, k, radius=0.01))

    def step() -> None:
        box["q"] = ctrl.step(box["q"]).q

    return Scene(label, prepare, step)


def breakdown_scene(label: str, stage: str, *, kernel: str = "compiled") -> Scene:
    """One stage of the Panda 4-level tick alone: ``"kinematics"``, ``"rows"`` or ``"solve"``.

    The controller steps untimed in ``prepare`` (so the scene follows the same
    trajectory); the timed part redoes one stage at the configuration reached.
    """
    scene = panda_scene(label, kernel=kernel, obstacles=3)
    ctrl, r = scene.controller, scene.controller.robot  # type: ignore[attr-defined]
    damping = ctrl.options.effective_damping
    box: dict = {}
    inner_prepare, inner_step = scene.prepare, scene.step

    def prepare(k: int) -> None:
        inner_prepare(k)
        inner_step()
        if stage != "kinematics":
            box["state"] = r.state(scene.q())  # type: ignore[attr-defined]
        if stage == "solve":
            box["levels"] = ctrl.levels(box["state"])

    def step() -> None:
        if stage == "kinematics":
            r.state(scene.q())  # type: ignore[attr-defined]
        elif stage == "rows":
            ctrl.levels(box["state"])
        else:
            hqp.solve(box["levels"], kernel=kernel, damping=damping)

    return Scene(label, prepare, step)


# --------------------------------------------------------------------------- PlaCo
class PlacoScene:
    """PlaCo's Panda tick, run by ``placo_tick.py`` in PlaCo's own virtual environment."""

    def __init__(self, venv: Path, spec: str) -> None:
        self.times: list[float] = []
        self.errors: list[float] = []
        self.label = "PlaCo KinematicsSolver (frame + joints task)"
        self.version = ""
        self.python, self.reason = _placo_python(venv, spec)
        panda = robots.load("panda")
        from hqp.robots.data import robot_file

        q0 = {
            panda.model.names[j]: float(panda.q0[panda.model.joints[j].idx_q])
            for j in range(1, panda.model.njoints)
        }
        fingers = ("panda_finger_joint1", "panda_finger_joint2")
        q0.update(dict.fromkeys(fingers, 0.035))
        self.config = {
            "urdf": str(robot_file("panda_description/urdf/panda_collision.urdf")),
            "frame": panda.ee_frame,
            "q0": q0,
            "locked": list(fingers),
            "dt": DT,
            "radius": RADIUS,
            "period": PERIOD,
            "warmup": WARMUP,
        }

    @property
    def available(self) -> bool:
        return self.python is not None

    def run(self, n: int) -> None:
        if self.python is None:
            return
        cfg = json.dumps({**self.config, "ticks": n})
        try:
            out = subprocess.run(
                [str(self.python), str(HERE / "placo_tick.py"), cfg],
                capture_output=True,
                text=True,
                timeout=600,
                check=True,
            )
            result = json.loads(out.stdout)
        except (subprocess.SubprocessError, OSError, ValueError) as exc:
            stderr = getattr(exc, "stderr", "") or ""
            self.reason = f"placo_tick.py failed: {exc} {stderr.strip()[-400:]}"
            self.python = None
            return
        self.times += result["times"]
        self.errors += result["position_errors"]
        self.version = f"PlaCo {result['placo']} (Pinocchio {result['pinocchio']})"

    @property
    def median_us(self) -> float:
        return summary(np.asarray(self.times))[0]


def _placo_python(venv: Path, spec: str) -> tuple[Path | None, str]:
    """PlaCo's interpreter in ``venv`` (created and filled on first use), or why not."""
    python = venv / "bin" / "python"
    check = [str(python), "-c", "import placo"]
    if python.exists() and subprocess.run(check, capture_output=True).returncode == 0:
        return python, ""
    print(f"PlaCo: installing {spec} into {venv} (once; its own Pinocchio) ...", flush=True)
    try:
        if not python.exists():
            subprocess.run(
                [sys.executable, "-m", "venv", str(venv)],
                check=True,
                capture_output=True,
                text=True,
                timeout=300,
            )
        subprocess.run(
            [str(python), "-m", "pip", "install", "--quiet", spec],
            check=True,
            capture_output=True,
            text=True,
            timeout=900,
        )
        subprocess.run(check, check=True, capture_output=True, text=True, timeout=120)
    except subprocess.CalledProcessError as exc:
        tail = (exc.stderr or exc.stdout or "").strip().splitlines()[-3:]
        why = " / ".join(tail)
        return None, f"{' '.join(exc.cmd[:4])} ... failed: {why[-300:]}"
    except (subprocess.SubprocessError, OSError) as exc:
        return None, f"could not set up {venv}: {exc}"
    return python, ""


def _default_placo_venv() -> Path:
    cache = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache"))
    return cache / "hqp-bench" / "placo-venv"


# --------------------------------------------------------------------------- report
def _versions() -> str:
    def v(name: str) -> str:
        try:
            return version(name)
        except PackageNotFoundError:
            return "-"

    try:
        rev = subprocess.run(
            ["git", "-C", str(HERE), "rev-parse", "--short", "HEAD"],
            capture_output=True,
            text=True,
            timeout=10,
        ).stdout.strip()
    except (subprocess.SubprocessError, OSError):
        rev = ""
    return (
        f"hqp {hqp.__version__}{f' ({rev})' if rev else ''}, Python {platform.python_version()}, "
        f"numpy {v('numpy')}, Pinocchio {v('pin')}, coal {v('coal')}, pin-pink {v('pin-pink')}, "
        f"DAQP {v('daqp')}, ProxQP {v('proxsuite')}, qpsolvers {v('qpsolvers')}"
    )


def _fmt(x: float) -> str:
    """Microseconds: one decimal below 100, none above."""
    if not np.isfinite(x):
        return "-"
    return f"{x:.1f}" if abs(x) < 100 else f"{x:.0f}"


def _ratio(a: float, b: float) -> str:
    if not (np.isfinite(a) and np.isfinite(b)) or b <= 0:
        return "-"
    return f"{a / b:.2f}" if a / b < 10 else f"{a / b:.1f}"


def _stats(scene: Scene | PlacoScene) -> tuple[float, float]:
    if not scene.times:
        return float("nan"), float("nan")
    return summary(np.asarray(scene.times))


def _error_mm(scene: Scene | PlacoScene) -> str:
    return f"{np.median(scene.errors) * 1e3:.1f}" if scene.errors else "-"


def _growth(xs: tuple[int, ...], meds: list[float]) -> dict:
    """Linear fit, and the marginal cost per unit over the lower and the upper half."""
    x, y = np.asarray(xs, dtype=float), np.asarray(meds)
    slope, intercept = np.polyfit(x, y, 1)
    fit = slope * x + intercept
    r2 = 1.0 - np.sum((y - fit) ** 2) / max(np.sum((y - y.mean()) ** 2), 1e-30)
    mid = len(x) // 2
    low = (y[mid] - y[0]) / (x[mid] - x[0])
    high = (y[-1] - y[mid]) / (x[-1] - x[mid])
    # At most linear: the upper half costs no more per unit than the lower half (25 % noise).
    return {
        "slope": slope,
        "intercept": intercept,
        "r2": r2,
        "low": low,
        "high": high,
        "range": (xs[0], xs[mid], xs[-1]),
        "linear": high <= 1.25 * max(low, 0.0) + 0.02 * y[0],
    }


def _growth_text(g: dict, unit: str) -> str:
    a, m, b = g["range"]
    verdict = "at most linear" if g["linear"] else "faster than linear"
    return (
        f"linear fit {g['intercept']:.0f} µs + {g['slope']:.1f} µs per {unit} (R² {g['r2']:.3f}); "
        f"marginal cost {g['low']:.1f} µs per {unit} from {a} to {m}, {g['high']:.1f} from {m} "
        f"to {b}: {verdict}"
    )


def _plot(
    path: Path, lv: list[Scene], ob: list[Scene], g_lv: dict, g_ob: dict, pink: float, stamp: str
) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(8.0, 3.1), dpi=100)
    for ax, xs, scenes, g, xlabel, title in (
        (axes[0], LEVEL_COUNTS, lv, g_lv, "priority levels", "24-link chain, 8 point tasks"),
        (
            axes[1],
            OBSTACLE_COUNTS,
            ob,
            g_ob,
            "sphere obstacles",
            "Panda, 4 levels, spheres clear of the arm",
        ),
    ):
        times = [np.asarray(s.times) * 1e6 for s in scenes]
        med = np.array([np.median(t) for t in times])
        q1 = np.array([np.percentile(t, 25) for t in times])
        q3 = np.array([np.percentile(t, 75) for t in times])
        ax.fill_between(xs, q1, q3, color="tab:blue", alpha=0.25, lw=0, label="25-75 %")
        ax.plot(xs, med, "o-", color="tab:blue", label="median")
        x = np.asarray(xs, dtype=float)
        ax.plot(x, g["slope"] * x + g["intercept"], "--", color="0.4", lw=1, label="linear fit")
        ax.set_xlabel(xlabel)
        ax.set_ylabel("µs per tick")
        ax.set_title(title, fontsize=10)
        ax.set_ylim(bottom=0)
        ax.grid(alpha=0.3)
    axes[1].axhline(pink, color="tab:red", lw=1, ls=":", label="Pink frame + posture")
    axes[0].legend(fontsize=8, loc="lower right")
    axes[1].legend(fontsize=8, loc="lower right")
    fig.suptitle(f"hqp control tick, compiled kernel ({stamp})", fontsize=10)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)


# --------------------------------------------------------------------------- main
def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ticks", type=int, default=2000, help="timed ticks per scene")
    parser.add_argument("--rounds", type=int, default=10, help="interleaved rounds")
    parser.add_argument("--quick", action="store_true", help="a short smoke run (100 ticks)")
    parser.add_argument("--plot", type=Path, help="write the scaling figure (PNG) here")
    parser.add_argument("--markdown", action="store_true", help="print Markdown tables")
    parser.add_argument("--placo-venv", type=Path, default=_default_placo_venv())
    parser.add_argument("--placo-spec", default=PLACO_SPEC, help="what pip installs")
    parser.add_argument("--no-placo", action="store_true", help="skip PlaCo")
    parser.add_argument(
        "--backends", action="store_true", help="also the Panda 4-level tick per backend"
    )
    args = parser.parse_args()
    warnings.filterwarnings("ignore")
    ticks, rounds = (100, 2) if args.quick else (args.ticks, max(1, args.rounds))
    per_round = max(1, ticks // rounds)
    md = args.markdown

    def show(title: str, header: list[str], rows: list[list[str]]) -> None:
        print(f"\n**{title}**\n" if md else f"\n{title}")
        print(table(header, rows, markdown=md), flush=True)

    started = datetime.datetime.now().astimezone()
    print(
        f"bench_control_tick: {started:%Y-%m-%d %H:%M %Z}, load average "
        f"{' '.join(f'{x:.2f}' for x in os.getloadavg())}, {os.cpu_count()} CPUs"
    )
    print(_versions())
    print(f"{ticks} timed ticks per scene in {rounds} interleaved rounds, after {WARMUP} warm-up")

    placo = None
    if not args.no_placo:
        placo = PlacoScene(args.placo_venv, args.placo_spec)
        if not placo.available:
            print(f"PlaCo: not run ({placo.reason})")

    print("setting up the scenes ...", flush=True)
    panda = {
        "c4": panda_scene(
            "hqp compiled, 4 levels (limits / 3 spheres / pose / posture)",
            kernel="compiled",
            obstacles=3,
        ),
        "c4_clear": panda_scene(
            "hqp compiled, 4 levels, 3 spheres clear of the arm",
            kernel="compiled",
            obstacles=3,
            headline=False,
        ),
        "p4": panda_scene("hqp python, 4 levels", kernel="python", obstacles=3),
        "c3": panda_scene(
            "hqp compiled, 3 levels (limits / pose / posture)", kernel="compiled", obstacles=None
        ),
        "p3": panda_scene("hqp python, 3 levels", kernel="python", obstacles=None),
        "pink_daqp": pink_scene("Pink solve_ik daqp (frame + posture task)", solver="daqp"),
        "pink_proxqp": pink_scene("Pink solve_ik proxqp", solver="proxqp"),
    }
    stages = {s: breakdown_scene(f"{s}", s) for s in ("kinematics", "rows", "solve")}
    others = [
        panda_scene(backend, obstacles=3, backend=backend)
        for backend in (hqp.BACKENDS if args.backends else ())
        if backend != "hqp"
    ]
    big = {
        "h_c": humanoid_scene("humanoid G1, 5 levels, compiled", kernel="compiled"),
        "h_p": humanoid_scene("humanoid G1, 5 levels, python", kernel="python"),
        "ch_c": chain_scene("100-link planar chain, 5 levels, compiled", kernel="compiled"),
        "ch_p": chain_scene("100-link planar chain, 5 levels, python", kernel="python"),
    }
    lv = [levels_scene(str(n), levels=n) for n in LEVEL_COUNTS]
    ob = [
        panda_scene(str(n), kernel="compiled", obstacles=n, headline=False) for n in OBSTACLE_COUNTS
    ]
    scenes = [*panda.values(), *stages.values(), *others, *big.values(), *lv, *ob]

    t_start = time.perf_counter()
    for i in range(rounds):
        n = per_round if i < rounds - 1 else ticks - per_round * (rounds - 1)
        for scene in scenes:
            gc.collect()
            scene.run(n)
        if placo is not None:
            placo.run(n)
        print(f"round {i + 1}/{rounds} done ({time.perf_counter() - t_start:.0f} s)", flush=True)
    blocks, block_ticks = (4, 50) if args.quick else (PAIRED_BLOCKS, PAIRED_TICKS)
    paired = paired_ratio(panda["c4"], panda["pink_daqp"], blocks=blocks, ticks=block_ticks)
    print(f"load average after the run {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    if placo is not None and placo.version:
        print(placo.version)

    # ---- 1. Panda, peers side by side
    pink = panda["pink_daqp"].median_us
    placo_med = placo.median_us if placo is not None and placo.times else float("nan")
    rows = []
    for scene in [*panda.values(), *([placo] if placo is not None and placo.times else [])]:
        med, p95 = _stats(scene)
        rows.append(
            [
                scene.label,
                _fmt(med),
                _fmt(p95),
                _ratio(med, pink),
                _ratio(med, placo_med),
                _error_mm(scene),
            ]
        )
    show(
        "Panda tick, same run (µs per tick)",
        ["controller", "median", "p95", "/ Pink daqp", "/ PlaCo", "ee error mm"],
        rows,
    )
    if placo is not None and not placo.times:
        print(f"PlaCo: not run ({placo.reason})")
    print(
        f"\nPaired: {panda['c4'].label} / {panda['pink_daqp'].label}, {blocks} alternating "
        f"blocks of {block_ticks} ticks each: median {paired[0]:.2f} "
        f"(quartiles {paired[1]:.2f} to {paired[2]:.2f})"
    )

    # ---- other backends
    if others:
        c4 = panda["c4"].median_us
        rows = []
        for scene in [panda["c4"], *others]:
            med, p95 = _stats(scene)
            rows.append([scene.label, _fmt(med), _fmt(p95), _ratio(med, c4), _error_mm(scene)])
        show(
            "Panda 4 levels (issue-8 balls) per backend (µs per tick)",
            ["backend", "median", "p95", "/ hqp compiled", "ee error mm"],
            rows,
        )

    # ---- breakdown
    c4 = panda["c4"].median_us
    rows = []
    for name, scene in stages.items():
        med, p95 = _stats(scene)
        rows.append([name, _fmt(med), _fmt(p95), f"{100 * med / c4:.0f} %"])
    rest = c4 - sum(s.median_us for s in stages.values())
    rows.append(
        [
            "the rest of Controller.step (guard, report, integration)",
            _fmt(rest),
            "",
            f"{100 * rest / c4:.0f} %",
        ]
    )
    show(
        "Where the Panda 4-level compiled tick goes (each stage timed alone, µs)",
        ["stage", "median", "p95", "of the tick"],
        rows,
    )

    # ---- 2./3. bigger robots
    rows = []
    for key, target in (
        ("h_c", TARGET_HUMANOID_US),
        ("h_p", None),
        ("ch_c", TARGET_CHAIN_US),
        ("ch_p", None),
    ):
        scene = big[key]
        med, p95 = _stats(scene)
        rows.append(
            [
                scene.label,
                _fmt(med),
                _fmt(p95),
                _ratio(med, pink),
                f"≤ {target:.0f}" if target else "",
                _error_mm(scene),
            ]
        )
    show(
        "Bigger robots (µs per tick)",
        ["tick", "median", "p95", "/ Pink daqp (Panda)", "target", "task error mm"],
        rows,
    )

    # ---- 4. scaling
    g_lv = _growth(LEVEL_COUNTS, [s.median_us for s in lv])
    g_ob = _growth(OBSTACLE_COUNTS, [s.median_us for s in ob])
    base = lv[0].median_us
    rows = [
        [s.label, _fmt(_stats(s)[0]), _fmt(_stats(s)[1]), _ratio(s.median_us, base)] for s in lv
    ]
    show(
        f"Cost against levels: {SWEEP_LINKS}-link planar chain, 8 point tasks (16 rows) split "
        "over 1-8 levels, compiled (µs)",
        ["levels", "median", "p95", "/ 1 level"],
        rows,
    )
    print(_growth_text(g_lv, "level"))
    base = ob[0].median_us
    rows = []
    for n, s in zip(OBSTACLE_COUNTS, ob, strict=True):
        ctrl = s.controller  # type: ignore[attr-defined]
        built = ctrl.levels(ctrl.robot.state(s.q()))  # type: ignore[attr-defined]
        count = sum(level.n_ineq for level in built if level.name == "obstacles")
        rows.append(
            [str(n), str(count), _fmt(_stats(s)[0]), _fmt(_stats(s)[1]), _ratio(s.median_us, base)]
        )
    show(
        "Cost against obstacles: Panda 4 levels, 0-16 spheres clear of the arm, compiled (µs)",
        ["spheres", "obstacle rows (last tick)", "median", "p95", "/ 0 spheres"],
        rows,
    )
    print(_growth_text(g_ob, "sphere"))

    # ---- targets
    h, ch = big["h_c"].median_us, big["ch_c"].median_us
    rows = [
        [
            "Panda 4 levels ≤ 1.0 x Pink (daqp), paired blocks",
            f"{paired[0]:.2f} x (run medians {c4 / pink:.2f} x)",
            "yes" if paired[0] <= TARGET_PINK_RATIO else "no",
        ],
        [
            "moonshot: ≤ 3 x PlaCo",
            f"{c4 / placo_med:.0f} x" if np.isfinite(placo_med) else "-",
            "-" if not np.isfinite(placo_med) else ("yes" if c4 <= 3 * placo_med else "no"),
        ],
        ["humanoid ≤ 0.5 ms", f"{h:.0f} µs", "yes" if h <= TARGET_HUMANOID_US else "no"],
        ["100-DOF chain ≤ 2 ms", f"{ch:.0f} µs", "yes" if ch <= TARGET_CHAIN_US else "no"],
        [
            "at most linear in levels",
            f"+{g_lv['slope']:.0f} µs/level",
            "yes" if g_lv["linear"] else "no",
        ],
        [
            "at most linear in obstacles",
            f"+{g_ob['slope']:.0f} µs/sphere",
            "yes" if g_ob["linear"] else "no",
        ],
    ]
    show("Issue-8 targets (compiled kernel)", ["target", "measured", "holds"], rows)

    if args.plot is not None:
        _plot(args.plot, lv, ob, g_lv, g_ob, pink, f"{started:%Y-%m-%d}")
        print(f"\nwrote {args.plot}")
    print(f"\ntotal {time.perf_counter() - t_start:.0f} s")


if __name__ == "__main__":
    main()
