"""The episode slider in a real JupyterLab, driven in Debian's headless Chromium by Playwright.

The test copies notebook 2 (and course.py) to a temporary folder, starts ``jupyter lab`` there on
127.0.0.1 with a token, opens the notebook, runs it, drags the slider of its step-through cell from
episode 1 to the last episode, and checks that the picture under the slider changed.  The two
screenshots (and one of the whole window) are saved (``RLDT_SCREENSHOT_DIR``, default: pytest's
temporary folder) to look at.

Nothing is tried twice: a slider whose picture is not redrawn fails the test, as it would fail a
student.  That is how it caught ipykernel 7.0 to 7.3 leaving a request from the page unread (the
kernel idle, the slider's new value never handled) in one run in five to ten; ipykernel 7.4 fixed it
(``environment.txt`` pins it, ``pyproject.toml`` sets the floor).

It needs the ``chromium`` package (``apt-get install chromium``; ``.ci/run`` installs it) and
Playwright, which is pointed at ``/usr/bin/chromium`` and never downloads a browser of its own.
It skips when either is missing.
"""

from __future__ import annotations

import io
import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest

CHROMIUM = Path(os.environ.get("RLDT_CHROMIUM", "/usr/bin/chromium"))
NOTEBOOKS = Path(__file__).resolve().parents[1] / "notebooks"
NOTEBOOK = "02_decision_trees.ipynb"
WIDGET_CELL = "02-steps-2"  # the step-through cell (see the notebook)
SERVER_START_S = 60
RUN_S = 120  # running the notebook in the page; it takes seconds
REDRAW_S = 20  # the redraw after a drag: usually under a second


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def jupyter_lab(tmp_path):
    """A JupyterLab server on a copy of notebook 2, yielding (url of the notebook, the folder it serves)."""
    pytest.importorskip("jupyterlab")
    root = tmp_path / "notebooks"
    root.mkdir()
    shutil.copy(NOTEBOOKS / NOTEBOOK, root / NOTEBOOK)
    shutil.copy(NOTEBOOKS / "course.py", root / "course.py")
    port, token = free_port(), secrets.token_hex(16)
    env = {k: v for k, v in os.environ.items() if k != "RLDT_FAST"}  # the real sliders, not fast mode's one frame
    # The server's user files (config, settings, workspaces) in the temporary folder, not the developer's home.
    env.update({name: str(tmp_path / folder) for name, folder in (
        ("JUPYTER_CONFIG_DIR", "config"), ("JUPYTER_RUNTIME_DIR", "runtime"),
        ("JUPYTERLAB_SETTINGS_DIR", "settings"), ("JUPYTERLAB_WORKSPACES_DIR", "workspaces"))})
    env["MPLBACKEND"] = "module://matplotlib_inline.backend_inline"
    # No "get notified about Jupyter news?" pop-up over the page (nor a request for the news).
    notification = tmp_path / "settings" / "@jupyterlab" / "apputils-extension" / "notification.jupyterlab-settings"
    notification.parent.mkdir(parents=True)
    notification.write_text('{"fetchNews": "false"}\n')
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(NOTEBOOKS.parent), env.get("PYTHONPATH")]))
    command = [sys.executable, "-m", "jupyterlab", "--no-browser", "--ip=127.0.0.1", f"--port={port}",
               f"--ServerApp.root_dir={root}", f"--IdentityProvider.token={token}",
               "--allow-root",  # CI runs as root
               "--LabApp.expose_app_in_browser=True",  # window.jupyterapp, to run the notebook's commands
               # nothing from the network: no news, no update check, no extension index
               "--LabApp.news_url=None", "--LabApp.check_for_updates_class=jupyterlab.NeverCheckForUpdate",
               "--LabApp.extension_manager=readonly"]
    log = open(tmp_path / "jupyter.log", "w")
    server = subprocess.Popen(command, cwd=root, env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    try:
        deadline = time.monotonic() + SERVER_START_S
        while True:
            try:
                urllib.request.urlopen(f"http://127.0.0.1:{port}/api/status?token={token}", timeout=2)
                break
            except OSError:
                if server.poll() is not None or time.monotonic() > deadline:
                    log.flush()
                    pytest.fail(f"jupyter lab did not start:\n{(tmp_path / 'jupyter.log').read_text()[-3000:]}")
                time.sleep(0.5)
        yield f"http://127.0.0.1:{port}/lab/tree/{NOTEBOOK}?token={token}", root
    finally:
        if server.poll() is None:
            os.killpg(server.pid, signal.SIGTERM)  # the server and the kernel it started
            try:
                server.wait(timeout=20)
            except subprocess.TimeoutExpired:
                os.killpg(server.pid, signal.SIGKILL)
        log.close()


def kernel_log_tail(root: Path, characters: int = 3000) -> str:
    """The end of jupyter lab's log (the kernel's warnings and tracebacks land there), for a failure message."""
    log = root.parent / "jupyter.log"
    return f"\n--- end of {log}:\n{log.read_text()[-characters:]}" if log.is_file() else ""


def image_of(png: bytes) -> np.ndarray:
    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(int)


@pytest.mark.browser
@pytest.mark.slow
@pytest.mark.timeout(300)
def test_moving_the_episode_slider_redraws_the_picture(jupyter_lab, tmp_path):
    if not CHROMIUM.is_file():
        pytest.skip(f"no Chromium at {CHROMIUM}: apt-get install chromium (or set RLDT_CHROMIUM)")
    sync_api = pytest.importorskip("playwright.sync_api")
    url, root = jupyter_lab
    shots = Path(os.environ.get("RLDT_SCREENSHOT_DIR") or tmp_path)
    shots.mkdir(parents=True, exist_ok=True)
    with sync_api.sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=str(CHROMIUM), headless=True,
                                             args=["--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage"])

        page = browser.new_page(viewport={"width": 1600, "height": 1100})
        try:
            page.goto(url)
            page.wait_for_function("window.jupyterapp && window.jupyterapp.shell.currentWidget "
                                   "&& window.jupyterapp.shell.currentWidget.sessionContext "
                                   "&& window.jupyterapp.shell.currentWidget.sessionContext.session", timeout=60_000)
            page.wait_for_function("window.jupyterapp.shell.currentWidget.sessionContext.session.kernel"
                                   " && window.jupyterapp.shell.currentWidget.sessionContext.session.kernel.status"
                                   " === 'idle'", timeout=60_000)
            # Not awaited: the command's promise settles only when every cell has run.
            page.evaluate("() => { window.jupyterapp.commands.execute('notebook:run-all-cells'); }")
            box = page.locator(".jp-OutputArea-output .widget-vbox").first
            try:
                box.wait_for(timeout=RUN_S * 1000)
            except sync_api.TimeoutError:
                page.screenshot(path=str(shots / "no_slider_after_run_all.png"))
                raise AssertionError(
                    f"the slider cell did not show its slider within {RUN_S} s of run-all: a cell failed, "
                    f"or the cells never reached the kernel{kernel_log_tail(root)}") from None
            picture = box.locator(".widget-output img")
            picture.wait_for(timeout=RUN_S * 1000)
            readout = box.locator(".widget-readout")
            assert readout.inner_text().strip() == "1"
            # The slider's redraw runs in the kernel after the cells run-all queued: let them finish first.
            # (Idle alone can be a gap between two queued cells; a queued or running cell's prompt reads [*].)
            page.wait_for_function("window.jupyterapp.shell.currentWidget.sessionContext.session.kernel.status"
                                   " === 'idle' && ![...document.querySelectorAll('.jp-InputPrompt')]"
                                   ".some((p) => p.innerText.includes('*'))", timeout=RUN_S * 1000)
            box.scroll_into_view_if_needed()
            page.wait_for_timeout(500)  # let the page settle after scrolling
            before_source = picture.get_attribute("src")
            before = box.screenshot(path=str(shots / "slider_episode_1.png"))

            # Drag the slider's handle to the right end of its track: the last episode.
            handle = box.locator(".noUi-handle")
            track = box.locator(".noUi-base").bounding_box()
            grip = handle.bounding_box()
            page.mouse.move(grip["x"] + grip["width"] / 2, grip["y"] + grip["height"] / 2)
            page.mouse.down()
            page.mouse.move(track["x"] + track["width"] + 40, grip["y"] + grip["height"] / 2, steps=12)
            page.mouse.up()
            # The readout follows the handle at once, in the page; the release sends the new value to the kernel.
            try:
                page.wait_for_function("(el) => el.innerText.trim() !== '1'", arg=readout.element_handle(),
                                       timeout=10_000)
            except sync_api.TimeoutError:
                page.screenshot(path=str(shots / "slider_not_moved.png"))
                raise AssertionError("dragging the slider's handle did not move its readout off episode 1") from None
            # The redraw replaces the picture (the Output widget is cleared and drawn again): wait for the new one.
            # Polled on a timer, not on animation frames, which headless Chromium may hold back.
            redrawn = ("([box, old]) => { const img = box.querySelector('.widget-output img');"
                       " return img !== null && img.complete && img.src !== old; }")
            dragged = time.monotonic()
            try:
                page.wait_for_function(redrawn, arg=[box.element_handle(), before_source], polling=250,
                                       timeout=REDRAW_S * 1000)
            except sync_api.TimeoutError:
                page.screenshot(path=str(shots / "no_redraw_after_drag.png"))  # what the page showed instead
                raise AssertionError(
                    f"the slider reads {readout.inner_text().strip()!r} but the picture was not redrawn within "
                    f"{REDRAW_S} s: the slider's new value did not reach the kernel, or the redraw failed there"
                    f"{kernel_log_tail(root)}") from None
            redraw_s = time.monotonic() - dragged
            page.wait_for_timeout(500)
            last = readout.inner_text().strip()
            after = box.screenshot(path=str(shots / f"slider_episode_{last}.png"))
            page.screenshot(path=str(shots / "jupyterlab.png"))  # the whole window, for a look
        finally:
            browser.close()
    print(f"redrawn {redraw_s:.1f} s after the drag")
    assert last == "10", f"the slider reads {last!r} after being dragged to its end"
    first, moved = image_of(before), image_of(after)
    assert first.shape == moved.shape, "the frame changed size as the slider moved"
    changed = np.any(first != moved, axis=2).mean()
    assert changed > 0.01, f"only {changed:.2%} of the pixels changed when the slider moved"
