"""The ``hqp`` console script: help texts, loopback by default, Ctrl-C exits cleanly."""

from __future__ import annotations

import contextlib
import os
import re
import signal
import subprocess
import sys
import threading
import time
import urllib.request
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from _demo_clients import listening_addresses

import hqp
from hqp import cli
from hqp.demos import cli as demo_cli

SCENES = ("panda", "planar", "dual_arm", "humanoid", "skiing", "legged", "torque", "cspace")


def test_hqp_help_names_the_demo_command(capsys):
    with pytest.raises(SystemExit) as exit_:
        cli.main(["--help"])
    assert exit_.value.code == 0
    out = capsys.readouterr().out
    assert "demo" in out and "hqp demo --help" in out


def test_hqp_demo_help_explains_every_scene_option_and_the_loopback_default(capsys):
    with pytest.raises(SystemExit) as exit_:
        cli.main(["demo", "--help"])
    assert exit_.value.code == 0
    out = capsys.readouterr().out
    for word in (*SCENES, "--host", "--port", "--rate", "--backend", "--obstacles", "--measure",
                 "--stack", "ghost", "space pause", "?scene=humanoid"):  # fmt: skip
        assert word in out, word
    for backend in hqp.BACKENDS:
        assert backend in out, backend
    assert "127.0.0.1" in out and "0.0.0.0" in out and "Ctrl-C" in out


def test_hqp_demo_rejects_an_unknown_scene_with_the_list_of_scenes(capsys):
    with pytest.raises(SystemExit) as exit_:
        cli.main(["demo", "kuka"])
    assert exit_.value.code == 2
    err = capsys.readouterr().err
    assert "invalid choice: 'kuka'" in err and all(s in err for s in SCENES)


def test_the_console_script_is_installed_next_to_the_interpreter():
    script = Path(sys.executable).with_name("hqp")
    assert script.is_file() and os.access(script, os.X_OK)
    out = subprocess.run([str(script), "--version"], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0 and out.stdout.strip() == f"hqp {hqp.__version__}"


def test_run_demo_listens_on_127_0_0_1_only_by_default(monkeypatch, capsys):
    servers = []
    real = demo_cli.start_server

    def recording(host, port):
        servers.append((host, real(host, port)))
        return servers[-1][1]

    monkeypatch.setattr(demo_cli, "start_server", recording)
    args = cli.build_parser().parse_args(["demo", "planar", "--port", "0"])
    stop = threading.Event()
    codes = []
    worker = threading.Thread(target=lambda: codes.append(demo_cli.run_demo(args, stop=stop)))
    worker.start()
    try:
        deadline = time.monotonic() + 30
        while "running at" not in capsys.readouterr().out and time.monotonic() < deadline:
            assert worker.is_alive()
            time.sleep(0.05)
        host, server = servers[0]
        port = server.get_port()
        assert host == "127.0.0.1"
        assert listening_addresses(port) == {"127.0.0.1"}
    finally:
        stop.set()
        worker.join(10)
    assert codes == [0]


@contextlib.contextmanager
def demo_process(**popen: Any) -> Iterator[subprocess.Popen]:
    """``hqp demo planar --port 0`` as a subprocess (text stdout, stderr merged), killed at exit."""
    script = Path(sys.executable).with_name("hqp")
    process = subprocess.Popen(
        [str(script), "demo", "planar", "--port", "0"],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        **popen,
    )
    try:
        yield process
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()


def test_ctrl_c_stops_the_demo_process_cleanly_within_5_seconds():
    with demo_process() as process:
        lines = []
        url = None
        deadline = time.monotonic() + 60
        while url is None and time.monotonic() < deadline:
            line = process.stdout.readline()
            if not line:
                break
            lines.append(line)
            match = re.search(r"running at (http://127\.0\.0\.1:(\d+)/)", line)
            if match:
                url, port = match.group(1), int(match.group(2))
        assert url, "".join(lines)
        assert listening_addresses(port) == {"127.0.0.1"}
        with urllib.request.urlopen(url, timeout=10) as response:
            assert response.status == 200
        t0 = time.monotonic()
        process.send_signal(signal.SIGINT)
        rest, _ = process.communicate(timeout=10)
        assert process.returncode == 0, "".join(lines) + rest
        assert time.monotonic() - t0 < 5.0
        assert "hqp demo stopped" in rest and "Traceback" not in rest


def test_hqp_demo_refuses_a_rate_of_0_hz_with_status_2_before_starting_a_server(
    monkeypatch, capsys
):
    monkeypatch.setattr(demo_cli, "start_server", lambda *a: pytest.fail("server started"))
    assert cli.main(["demo", "--rate", "0"]) == 2
    assert "--rate must be between 1 and 2000 Hz" in capsys.readouterr().err


def test_hqp_demo_refuses_a_broken_stack_file_with_status_2_naming_file_and_key_first(
    monkeypatch, capsys, tmp_path
):
    monkeypatch.setattr(demo_cli, "start_server", lambda *a: pytest.fail("server started"))
    path = tmp_path / "bad.yaml"
    path.write_text("hqp_stack: 1\nrobot: {preset: planar}\ntasks: {}\nstack: tip\n")
    assert cli.main(["demo", "--stack", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("hqp demo: ") and "bad.yaml: tasks: expected at least one task" in err


def test_ctrl_c_stops_a_demo_started_with_sigint_ignored():
    # A background job (or a parent ignoring SIGINT, as the full test run's did) hands the
    # demo an ignored SIGINT: Python then installs no KeyboardInterrupt and Ctrl-C hung it.
    ignore_sigint = lambda: signal.signal(signal.SIGINT, signal.SIG_IGN)  # noqa: E731
    with demo_process(preexec_fn=ignore_sigint) as process:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and "running at" not in process.stdout.readline():
            pass
        process.send_signal(signal.SIGINT)
        rest, _ = process.communicate(timeout=10)
        assert process.returncode == 0 and "hqp demo stopped" in rest
