"""Fixtures for real-browser tests of viser apps (headless Chromium via Playwright).

Needs Debian's Chromium at /usr/bin/chromium (Playwright's own browser download does not
work on our machines) and the ``playwright`` Python package. Both missing pieces FAIL the
tests loudly: run ``bash .ci/install-browser``.

Fixtures:
  chromium_path  path of the browser binary (fails the test if unusable)
  browser        one headless Chromium per session, SwiftShader WebGL
  page           a fresh context + page per test, 1280x800 viewport, device scale 1
  viser_server   a ViserServer on 127.0.0.1 and a free port (verbose=False; viser 1.1.1
                 still prints its banner, pytest captures it), stopped afterwards
  screenshot     ``screenshot("name")`` saves test-artifacts/<test>--name.png

Every test under tests/e2e is marked ``e2e`` (deselect with ``-m "not e2e"``). When a
test fails, a screenshot of its page is saved to test-artifacts/failures/.
"""

from __future__ import annotations

import importlib.util
import os
import sys
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

# Make `import viser_harness` work from any test here, whatever pytest's rootdir,
# pythonpath or import mode (the repo uses --import-mode=importlib, which does not put
# test directories on sys.path).
_HERE = Path(__file__).resolve().parent
if str(_HERE) not in sys.path:
    sys.path.insert(0, str(_HERE))

from viser_harness import (  # noqa: E402
    CHROMIUM_ARGS,
    CHROMIUM_PATH,
    INSTALL_HINT,
    VIEWPORT,
    save_screenshot,
    start_viser_server,
)


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line("markers", "e2e: real-browser test (headless Chromium)")


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    for item in items:
        if _HERE in Path(str(item.path)).resolve().parents:
            item.add_marker(pytest.mark.e2e)


@pytest.hookimpl(wrapper=True)
def pytest_runtest_makereport(item: pytest.Item, call: pytest.CallInfo[None]) -> Any:
    """On a failed test, keep a screenshot of its page for the post-mortem."""
    report = yield
    if report.when == "call" and report.failed:
        page = getattr(item, "funcargs", {}).get("page")
        if page is not None:
            try:
                if not page.is_closed():
                    path = save_screenshot(page, f"failures/{item.name}")
                    report.sections.append(("e2e failure screenshot", str(path)))
            except Exception as error:  # never mask the real failure
                report.sections.append(("e2e failure screenshot", f"not saved: {error}"))
    return report


@pytest.fixture(scope="session")
def chromium_path() -> Path:
    """The Chromium binary; fails (never skips) when the browser stack is missing."""
    if importlib.util.find_spec("playwright") is None:
        pytest.fail(
            "The Python package `playwright` is not installed, so the real-browser tests "
            f"cannot run. Install the dev extras (pip install playwright) and {INSTALL_HINT}.",
            pytrace=False,
        )
    if not (CHROMIUM_PATH.is_file() and os.access(CHROMIUM_PATH, os.X_OK)):
        pytest.fail(
            f"{CHROMIUM_PATH} is missing, so the real-browser tests cannot run: "
            f"{INSTALL_HINT}. (Playwright's own browser download does not work here.)",
            pytrace=False,
        )
    return CHROMIUM_PATH


@pytest.fixture(scope="session")
def browser(chromium_path: Path) -> Iterator[Any]:
    """One headless Chromium for the whole session."""
    from playwright.sync_api import sync_playwright

    with sync_playwright() as playwright:
        instance = playwright.chromium.launch(
            executable_path=str(chromium_path), headless=True, args=list(CHROMIUM_ARGS)
        )
        try:
            yield instance
        finally:
            instance.close()


@pytest.fixture()
def page(browser: Any) -> Iterator[Any]:
    """A fresh browser context and page with a fixed 1280x800 viewport at scale 1."""
    context = browser.new_context(viewport=dict(VIEWPORT), device_scale_factor=1)
    context.set_default_timeout(15_000)
    new_page = context.new_page()
    console_errors: list[str] = []
    new_page.on(
        "console", lambda msg: console_errors.append(msg.text) if msg.type == "error" else None
    )
    new_page.on("pageerror", lambda error: console_errors.append(f"pageerror: {error}"))
    new_page.console_errors = console_errors  # type: ignore[attr-defined]
    try:
        yield new_page
    finally:
        context.close()


@pytest.fixture()
def viser_server() -> Iterator[Any]:
    """A ViserServer bound to 127.0.0.1 on a free port; stopped after the test."""
    server = start_viser_server()
    try:
        yield server
    finally:
        server.stop()


@pytest.fixture()
def screenshot(page: Any, request: pytest.FixtureRequest) -> Callable[[str], Path]:
    """``screenshot("after-drag")`` -> test-artifacts/<test name>--after-drag.png."""

    def take(name: str) -> Path:
        return save_screenshot(page, f"{request.node.name}--{name}")

    return take
