"""``rheo watch`` in headless Chromium against a real emulator (issue 16, point 2).

An emulator serves the blank scene; a test client (the one that controls it) spins the
cylinder at 2 rad/s with the camera acquiring at 2 Hz; a watcher on free ports shows it. The
page, opened in headless Chromium through chromedriver (Debian's ``chromium`` and
``chromium-driver``), must show the instrument's Omega and sim time exactly (the instrument
stands still between advances in LOCKSTEP), the camera's newest frame, and two plots whose
traces are drawn (pixels of the trace colours counted in the canvases' screenshots). Then
``rheo watch`` as a command: it prints the page's address, serves the state, and Ctrl-C ends
it with exit status 130; ``rheo run --watch`` serves a run's instrument. Every wait polls a
condition with a deadline.
"""

from __future__ import annotations

import io
import json
import os
import shutil
import signal
import subprocess
import sys
import time
import urllib.request
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from child_signals import default_sigint  # tests/child_signals.py
from click.testing import CliRunner

from granular_raft.drivers import Rheometer
from granular_raft.protocols.cli.main import main
from granular_raft.protocols.run.launcher import EmbeddedEmulator
from granular_raft.protocols.watch.watcher import Watcher

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
CHROMEDRIVER = shutil.which("chromedriver") or "/usr/bin/chromedriver"
SPEED_COLOUR = (0x1F, 0x5F, 0xBF)  # watch.js: the Omega trace
TORQUE_COLOUR = (0xC0, 0x39, 0x2B)  # watch.js: the torque trace
DEADLINE_S = 20.0

pytestmark = pytest.mark.timeout(180)


def until(condition: Callable[[], Any], what: str, deadline_s: float = DEADLINE_S,
          step: Callable[[], None] | None = None) -> Any:
    """Poll ``condition`` (calling ``step`` between tries) until it is truthy or the deadline."""
    end = time.monotonic() + deadline_s
    while True:
        value = condition()
        if value:
            return value
        if time.monotonic() > end:
            pytest.fail(f"timed out waiting for {what}")
        if step is not None:
            step()
        else:
            time.sleep(0.05)


@pytest.fixture(scope="module")
def emulator() -> Iterator[EmbeddedEmulator]:
    with EmbeddedEmulator("blank", seed=7) as emu:
        yield emu


@pytest.fixture(scope="module")
def spinning(emulator: EmbeddedEmulator) -> Iterator[Rheometer]:
    """The controlling client: motor on at 2 rad/s, camera acquiring at 2 Hz."""
    with Rheometer(emulator.control, timeout_s=60.0) as rheo:
        for command in ("MODE CSR", "SPE 2", "MOT ON", "CAM:RATE 2", "CAM:ACQ ON"):
            rheo.write(command)
        yield rheo


def browser() -> Any:
    webdriver = pytest.importorskip("selenium.webdriver")
    from selenium.webdriver.chrome.service import Service

    if not (os.access(CHROMIUM, os.X_OK) and os.access(CHROMEDRIVER, os.X_OK)):
        pytest.skip("needs Debian's chromium and chromium-driver (apt-get install -y "
                    "chromium chromium-driver)")
    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for argument in ("--headless=new", "--no-sandbox", "--disable-gpu",
                     "--disable-dev-shm-usage", "--window-size=1300,950"):
        options.add_argument(argument)
    return webdriver.Chrome(service=Service(CHROMEDRIVER), options=options)


def colour_pixels(png: bytes, colour: tuple[int, int, int], tolerance: int = 40) -> int:
    """Pixels of a screenshot within ``tolerance`` (per channel) of ``colour``."""
    from PIL import Image

    rgb = np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(int)
    return int(np.all(np.abs(rgb - np.array(colour)) <= tolerance, axis=-1).sum())


def test_the_page_shows_the_instrument_live(emulator: EmbeddedEmulator,
                                            spinning: Rheometer) -> None:
    rheo = spinning
    with Watcher(emulator.control, emulator.stream, port=0, poll_s=0.1,
                 camera_s=0.2) as watcher:
        state = watcher.state
        # the subscription takes a moment to reach the server: advance until samples come
        until(lambda: state.update((-1, 0))["stream"]["received"] > 0, "the first samples",
              step=lambda: rheo.advance(0.5))
        rheo.advance(2.0)
        now = rheo.time_s
        omega = rheo.speed_rad_s

        def settled() -> bool:
            update = state.update((-1, 0))
            last = update["stream"]["last"]
            frame = update["camera"]["frame"]
            return (last is not None and last["t_s"] == pytest.approx(now)
                    and update["status"].get("time_s") == now and frame is not None
                    and frame["sim_time_s"] >= now - 1.0)

        until(settled, "the watcher to catch up with the instrument")
        driver = browser()
        try:
            from selenium.webdriver.common.by import By

            driver.get(watcher.url)

            def shown(element_id: str) -> str:
                return driver.find_element(By.ID, element_id).get_attribute("data-value") or ""

            until(lambda: shown("time") and float(shown("time")) == now,
                  "the page to show the sim time")
            assert float(shown("meas-speed")) == pytest.approx(omega, rel=1e-12)
            assert float(shown("stream-t")) == pytest.approx(now)
            assert omega == pytest.approx(2.0, rel=1e-3)
            assert driver.find_element(By.ID, "motor").text == "ON"
            assert driver.find_element(By.ID, "mode").text == "CSR"
            assert float(shown("speed-setpoint")) == 2.0
            assert driver.find_element(By.ID, "connection").text == "connected"
            assert " 0 lost" in driver.find_element(By.ID, "stream").text
            until(lambda: driver.execute_script(
                "const f = document.getElementById('frame');"
                "return !f.hidden && f.complete && f.naturalWidth;") == 256,
                "the camera frame")
            assert "exposed at t =" in driver.find_element(By.ID, "camera-message").text
            for canvas, colour in (("plot-speed", SPEED_COLOUR),
                                   ("plot-torque", TORQUE_COLOUR)):
                element = driver.find_element(By.ID, canvas)
                drawn = until(lambda e=element, c=colour: colour_pixels(e.screenshot_as_png, c)
                              > 300, f"the trace in {canvas}")
                assert drawn
            page = driver.get_screenshot_as_png()
            assert colour_pixels(page, SPEED_COLOUR) > 300
        finally:
            driver.quit()
    assert rheo.ask("SYST:LOCK?") == "NONE"  # the watcher took no control


def test_the_trace_source_sees_what_the_stream_sees(emulator: EmbeddedEmulator,
                                                   spinning: Rheometer) -> None:
    rheo = spinning
    with Watcher(emulator.control, None, port=0, source="trace") as watcher:
        rheo.advance(1.0)
        now = rheo.time_s

        def caught_up() -> dict | None:
            last = watcher.state.update((-1, 0))["stream"]["last"]
            return last if last is not None and last["t_s"] == pytest.approx(now) else None

        last = until(caught_up, "the trace source to reach the instrument's time")
        assert last["speed_rad_s"] == pytest.approx(2.0, rel=1e-3)
        assert watcher.state.update((-1, 0))["stream"]["lost"] == 0


def test_rheo_watch_prints_its_page_and_ctrl_c_is_130(emulator: EmbeddedEmulator,
                                                      spinning: Rheometer) -> None:
    process = subprocess.Popen(
        [sys.executable, "-c", "from granular_raft.protocols.cli.main import main; main()",
         "watch", emulator.control, "--stream", emulator.stream, "--port", "0"],
        stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        preexec_fn=default_sigint)  # noqa: PLW1509 - only signal.signal runs in the child
    try:
        assert process.stdout is not None
        lines = [process.stdout.readline() for _ in range(2)]
        assert lines[0].strip() == f"watching {emulator.control} (stream {emulator.stream})"
        word, _, url = lines[1].strip().partition(" ")
        assert word == "page" and url.startswith("http://127.0.0.1:"), lines

        def polled() -> dict:
            with urllib.request.urlopen(url + "state", timeout=10) as reply:
                update = json.load(reply)
            return update if update["status"].get("connected") else {}

        update = until(polled, "the first poll")
        assert update["status"]["scene"] == "blank" and update["status"]["motor"] == "ON"
        process.send_signal(signal.SIGINT)
        _, stderr = process.communicate(timeout=20)
        assert process.returncode == 130, stderr
        assert "watch stopped" in stderr and "Traceback" not in stderr
    finally:
        if process.poll() is None:
            process.kill()
            process.wait(10)


def test_rheo_run_watch_serves_the_run(emulator: EmbeddedEmulator, spinning: Rheometer,
                                       tmp_path: Path) -> None:
    procedure = tmp_path / "short.yaml"
    procedure.write_text("name: short\nsteps:\n  - configure: {mode: CSR, speed_rad_s: 1.0}\n"
                         "  - motor: on\n  - hold: {duration_s: 1}\n")
    result = CliRunner().invoke(main, ["run", str(procedure), "--connect", emulator.control,
                                       "--stream", emulator.stream, "--watch",
                                       "--watch-port", "0", "--quiet",
                                       "--out", str(tmp_path / "short.h5")])
    assert result.exit_code == 0, result.output
    assert "watch the run at http://127.0.0.1:" in result.output
