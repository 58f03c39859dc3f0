"""The explorer in a real browser: JupyterLab on 127.0.0.1 runs a notebook calling
``explore``, headless Chromium (Debian's ``chromium``, driven by Playwright) moves the beta
slider, and the figure changes with no error on the page.

Screenshots (``explore_before.png``, ``explore_after.png`` and the figure alone,
``figure_before.png``, ``figure_after.png``) and ``latency.json`` (slider move to redraw,
measured, not asserted) are left in the test's ``tmp_path``.  Skipped only where Chromium,
Playwright, JupyterLab or ipywidgets is not installed (``.ci/run`` installs them).
"""

from __future__ import annotations

import contextlib
import json
import os
import secrets
import shutil
import signal
import socket
import statistics
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pytest

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
                 "--no-first-run", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync"]

#: The notebook the browser opens (written at run time into the test's directory).
CELL = """from supercav_ctrl.interactive import explore

ex = explore("afosmc", "step", params=["beta", "lambda1", "vehicle.V"])
ex"""

#: JupyterLab must not reach the network: no news, no update check, no extension manager.
LAB_OPTIONS = ["--no-browser", "--allow-root", "--ServerApp.ip=127.0.0.1",
               "--ServerApp.port_retries=0", "--LabApp.news_url=None",
               "--LabApp.extension_manager=readonly",
               "--LabApp.check_for_updates_class=jupyterlab.NeverCheckForUpdate",
               "--LabApp.expose_app_in_browser=True", "--ServerApp.terminals_enabled=False"]
DISABLED = {"@jupyterlab/apputils-extension:announcements": True,
            "@jupyterlab/extensionmanager-extension:plugin": True}

FIGURE = "img.sc-explore-figure"
HANDLE = ".sc-slider-beta .noUi-handle"
CODE = ".jupyter-widgets pre"
STDERR = "[data-mime-type='application/vnd.jupyter.stderr']"


def _requirements():
    for module in ("playwright.sync_api", "jupyterlab", "ipywidgets", "nbformat"):
        pytest.importorskip(module)
    if not os.access(CHROMIUM, os.X_OK):
        pytest.skip("Debian's chromium is not installed (apt-get install -y chromium)")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def write_notebook(path: Path, source: str = CELL) -> Path:
    import nbformat

    nb = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell(source)])
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3",
                                 "language": "python"}
    nbformat.write(nb, path)
    return path


@contextlib.contextmanager
def jupyter_lab(root: Path, timeout: float = 60.0):
    """JupyterLab serving ``root`` on 127.0.0.1 (its own config, data and runtime dirs);
    yields the base URL and the token, and stops the server (and its kernels) after."""
    home = root / "jupyter"
    (home / "config" / "labconfig").mkdir(parents=True, exist_ok=True)
    (home / "config" / "labconfig" / "page_config.json").write_text(
        json.dumps({"disabledExtensions": DISABLED}))
    env = {**os.environ, "JUPYTER_CONFIG_DIR": str(home / "config"),
           "JUPYTER_DATA_DIR": str(home / "data"), "JUPYTER_RUNTIME_DIR": str(home / "run"),
           "IPYTHONDIR": str(home / "ipython"), "JUPYTER_PLATFORM_DIRS": "1"}
    port, token = _free_port(), secrets.token_hex(16)
    log = open(root / "jupyterlab.log", "w")  # closed below, with the server
    proc = subprocess.Popen(
        [sys.executable, "-m", "jupyterlab", *LAB_OPTIONS, f"--ServerApp.port={port}",
         f"--IdentityProvider.token={token}", f"--ServerApp.root_dir={root}"],
        env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    base = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + timeout
        while True:
            try:
                with urllib.request.urlopen(f"{base}/api/status?token={token}", timeout=2):
                    break
            except OSError:
                if proc.poll() is not None or time.monotonic() > deadline:
                    raise RuntimeError("JupyterLab did not start: "
                                       + (root / "jupyterlab.log").read_text()[-2000:]) from None
                time.sleep(0.2)
        yield base, token
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(15)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(5)
        log.close()


@contextlib.contextmanager
def chromium(profile: Path):
    """A page of headless Chromium (a fresh profile), and the page errors it raised."""
    from playwright.sync_api import sync_playwright

    with sync_playwright() as pw:
        ctx = pw.chromium.launch_persistent_context(
            str(profile), executable_path=CHROMIUM, headless=True, args=CHROMIUM_ARGS,
            viewport={"width": 1300, "height": 2000})
        try:
            page = ctx.pages[0] if ctx.pages else ctx.new_page()
            errors = []
            page.on("pageerror", lambda exc: errors.append(str(exc)))
            yield page, errors
        finally:
            ctx.close()


def open_explorer(page, base: str, token: str, name: str, timeout_ms: int = 90_000):
    """Open notebook ``name`` in JupyterLab, run it, and wait for the explorer's figure."""
    page.goto(f"{base}/lab/tree/{name}?token={token}", wait_until="domcontentloaded")
    page.wait_for_function("() => window.jupyterapp && window.jupyterapp.shell.currentWidget"
                           " && window.jupyterapp.shell.currentWidget.content"
                           " && window.jupyterapp.shell.currentWidget.sessionContext",
                           timeout=timeout_ms)
    page.wait_for_function("() => window.jupyterapp.shell.currentWidget.sessionContext"
                           ".kernelDisplayStatus === 'idle'", timeout=timeout_ms)
    # not awaited: the command's promise need not settle while the output keeps changing
    page.evaluate("() => { window.jupyterapp.commands.execute('notebook:run-all-cells'); }")
    page.wait_for_selector(f"{FIGURE}, {STDERR}", state="visible", timeout=timeout_ms)
    if page.locator(STDERR).count():
        raise AssertionError("the cell failed: " + page.locator(STDERR).first.inner_text())
    page.wait_for_function(f"() => document.querySelector('{FIGURE}').naturalWidth > 0",
                           timeout=timeout_ms)


def move_and_time(page, action, timeout_ms: int = 30_000) -> float:
    """Seconds from ``action()`` (a slider move) to the figure's new image on the page."""
    old = page.get_attribute(FIGURE, "src")
    t0 = time.perf_counter()
    action()
    page.wait_for_function(
        f"old => {{ const img = document.querySelector('{FIGURE}');"
        " return img.src !== old && img.complete && img.naturalWidth > 0; }",
        arg=old, timeout=timeout_ms)
    return time.perf_counter() - t0


def settle(page, quiet: float = 0.6, timeout: float = 30.0) -> None:
    """Wait until the figure has not changed for ``quiet`` seconds (the last run drawn)."""
    src, end = page.get_attribute(FIGURE, "src"), time.monotonic() + timeout
    while time.monotonic() < end:
        time.sleep(quiet)
        src, old = page.get_attribute(FIGURE, "src"), src
        if src == old:
            return


def drag(page, selector: str, dx: float) -> None:
    box = page.locator(selector).bounding_box()
    x, y = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    page.mouse.move(x, y)
    page.mouse.down()
    page.mouse.move(x + dx, y, steps=8)
    page.mouse.up()


def page_errors(page, errors) -> list[str]:
    """What on the page says something went wrong: uncaught exceptions, a kernel's stderr
    or traceback, a widget that could not be shown, the explorer's own error line."""
    found = list(errors)
    text = page.inner_text(".jp-Notebook")
    found += [w for w in ("Traceback", "Error displaying widget", "error:") if w in text]
    if page.locator(STDERR).count():
        found.append("stderr: " + page.locator(STDERR).first.inner_text())
    return found


@pytest.mark.browser
def test_a_slider_moved_in_jupyterlab_redraws_the_figure(tmp_path):
    _requirements()
    write_notebook(tmp_path / "explore.ipynb")
    with jupyter_lab(tmp_path) as (base, token), chromium(tmp_path / "profile") as (page,
                                                                                  errors):
        try:
            open_explorer(page, base, token, "explore.ipynb")
        except Exception:
            page.screenshot(path=tmp_path / "failed.png")
            raise
        page.wait_for_selector(HANDLE, state="visible")
        code_before = page.inner_text(CODE)
        assert "sc.afosmc()" in code_before
        page.screenshot(path=tmp_path / "explore_before.png")
        figure_before = page.locator(FIGURE).screenshot(path=tmp_path / "figure_before.png")
        drag_latency = move_and_time(page, lambda: drag(page, HANDLE, 60))
        page.wait_for_function(f"() => document.querySelector('{CODE}').innerText"
                               ".includes('--set beta=')", timeout=30_000)
        settle(page)  # the drag's last value drawn
        keys = []
        for _ in range(5):  # single moves, one step back each: the latency of a redraw
            page.locator(HANDLE).focus()
            keys.append(move_and_time(page, lambda: page.keyboard.press("ArrowLeft")))
        page.screenshot(path=tmp_path / "explore_after.png")
        figure_after = page.locator(FIGURE).screenshot(path=tmp_path / "figure_after.png")
        code_after = page.inner_text(CODE)
        problems = page_errors(page, errors)
    latency = {"drag_to_redraw_s": drag_latency, "key_to_redraw_s": keys,
               "key_to_redraw_median_s": statistics.median(keys)}
    (tmp_path / "latency.json").write_text(json.dumps(latency, indent=1))
    print(f"browser latency (slider move -> redraw): {json.dumps(latency)}; files in {tmp_path}")
    assert problems == []
    assert figure_after != figure_before  # the plot changed
    assert "sc.afosmc(beta=" in code_after and code_after != code_before
    for name in ("explore_before.png", "explore_after.png", "figure_before.png",
                 "figure_after.png"):
        assert (tmp_path / name).stat().st_size > 10_000
