"""The docs' code blocks run as written, so they cannot drift from the code.

Each file's ```python blocks run in order in one fresh namespace, with nothing
prepared outside the file: its first block does its own imports. A traceback
names the file and the block ("docs/tasks.md, block 3"), and its line numbers
are those of the Markdown file.
"""

from __future__ import annotations

import linecache
import re
import traceback
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent

# Every Markdown file with ```python blocks (checked below: a new one must be added here).
DOCS = (
    "README.md",
    "docs/robots.md",
    "docs/tasks.md",
    "docs/stacks.md",
    "docs/theory.md",
    "docs/demo.md",
    "docs/planning.md",
    "docs/dynamics.md",
    "docs/reliability.md",
)

# Figures the docs state, read from the namespace the blocks leave:
# expression -> the value the docs give.
FIGURES = {
    "README.md": {
        "step.errors['ee'] < 1e-4": True,  # the control-loop quick start reaches its target
        "step.min_distance >= 0.03": True,  # ... and keeps d_safe from the ball
    },
    "docs/robots.md": {
        "arm.nq, len(robot.geometry_names)": (7, 13),
        "ur10.ee_frame, ur10.nq": ("tool0", 6),  # from_urdf's defaults: the chain's tip
        "'tip of the longest chain' in ur10.description": True,
        "list(ball.velocity)": [0.0, 0.1, 0.0],
    },
    "docs/tasks.md": {
        "round(ratio, 3)": 0.358,  # 3.4: ||e|| / ||e(0)|| after 0.2 s
        "[round(float(x), 4) for x in e0]": [-0.1823, -0.4878],  # desired minus actual
        "refused.startswith(\"planar has no frame 'hand'\")": True,  # Stack.bind validates
        "level.name, level.A.shape": ("tracking + soft posture", (6, 4)),  # weights share a level
        "round(float(T.PostureTask(jaco, turned).error(sj)[0]), 3)": -2.283,  # continuous joint
        "same": True,  # control.step == the first tick of a Controller
        # The counts depend on the damping and the controller's options: bounded, not pinned.
        "res.reason, res.limits_added, 20 <= res.iterations <= 40": ("converged", True, True),
        "len(path) == res.iterations": True,
        "out.reason, out.attempts, 10 <= out.iterations <= 20": ("unreachable", 1, True),
    },
    "docs/theory.md": {
        "round(lam, 6)": 0.25,  # λ(0.2) with d_m = 0.1, n = 2
    },
    "docs/demo.md": {
        "type(result).__name__": "StepResult",
    },
    "docs/planning.md": {
        "space.shape, round(space.free_fraction, 3)": ((64, 64), 0.698),
        "path.found, round(path.length, 3), len(path.waypoints)": (True, 4.01, 2),
        "round(path.joint_waypoints[-1, 0] + 2 * math.pi, 12)": 1.2,  # round through ±π
        "error < 1e-3, round(closest, 2)": (True, 0.13),  # plan + on-line control reaches B
    },
    "docs/dynamics.md": {
        "result.torque.shape, round(run.results[0].min_distance, 3)": ((7,), 0.05),
        # the virtual force pushes the elbow out of the 0.15 m zone; the hand holds its pose
        "round(min(p.distance for p in robot.state(run.q[-1]).distances([ball])), 3)": 0.157,
        "run.results[-1].errors['position'] < 1e-5": True,
    },
    "docs/reliability.md": {
        "refused, recovered.fault, list(tip.target.translation)": (
            "InvalidTargetError",
            None,
            [1.2, 0.8, 0.0],
        ),  # a NaN target refused; the loop recovers
        "all(\"level 'tip'\" in step.fault for step in braking)": True,
        "[round(a - b, 9) for a, b in zip(speeds, speeds[1:])]": [0.1, 0.1],  # a_max dt
    },
}

_FENCE = re.compile(r"^```\s*(\S*)\s*$")


def code_blocks(path: str, language: str) -> list[tuple[int, str]]:
    """``(line, source)`` of every fenced block of ``language``; ``line`` is 1-based."""
    blocks: list[tuple[int, str]] = []
    opened: tuple[int, str] | None = None  # (line of the fence, its language)
    body: list[str] = []
    for number, line in enumerate((ROOT / path).read_text().splitlines(), start=1):
        fence = _FENCE.match(line)
        if opened is None:
            if fence:
                opened, body = (number, fence.group(1)), []
        elif fence and not fence.group(1):
            if opened[1] == language:
                blocks.append((opened[0] + 1, "\n".join(body) + "\n"))
            opened = None
        else:
            body.append(line)
    assert opened is None, f"{path}: the code block opened at line {opened[0]} is never closed"
    return blocks


def run_python_blocks(path: str) -> dict:
    """Run the file's python blocks in order in one fresh namespace; fail naming the block."""
    blocks = code_blocks(path, "python")
    assert blocks, f"{path} has no ```python block: nothing would be tested"
    namespace: dict = {"__name__": "__docs__"}
    for index, (line, source) in enumerate(blocks, start=1):
        where = f"{path}, block {index}"
        # Padding with blank lines makes traceback line numbers those of the file;
        # linecache lets the traceback quote the failing line.
        padded = "\n" * (line - 1) + source
        linecache.cache[where] = (len(padded), None, padded.splitlines(True), where)
        try:
            exec(compile(padded, where, "exec"), namespace)
        except Exception:
            pytest.fail(
                f"{where} (line {line}) fails:\n{traceback.format_exc(limit=-3)}",
                pytrace=False,
            )
    return namespace


@pytest.mark.parametrize("path", DOCS)
def test_the_python_blocks_of_each_doc_run_in_order_and_give_the_figures_it_states(path):
    namespace = run_python_blocks(path)
    for expression, stated in FIGURES.get(path, {}).items():
        value = eval(expression, namespace)
        assert value == stated, f"{path}: {expression} is {value!r}; the docs say {stated!r}"


def test_every_markdown_file_with_python_blocks_is_run():
    files = ["README.md", *(p.relative_to(ROOT).as_posix() for p in (ROOT / "docs").glob("*.md"))]
    with_python = {f for f in files if code_blocks(f, "python")}
    assert with_python <= set(DOCS), f"add to DOCS: {sorted(with_python - set(DOCS))}"


def test_readme_test_command_is_the_command_ci_runs():
    commands = [src.strip() for _, src in code_blocks("README.md", "bash") if "pytest" in src]
    assert len(commands) == 1, f"README.md: expected one bash block with pytest, got {commands}"
    lines = (ROOT / ".ci/run").read_text().splitlines()
    marker = next(i for i, line in enumerate(lines) if "keep the two in sync" in line)
    ci_command = next(line.strip() for line in lines[marker + 1 :] if line.strip())
    assert commands[0] == ci_command
