"""The page end to end in headless Chromium (selenium): draw with pointer events, check what is drawn.

Needs Debian's ``chromium`` and ``chromium-driver`` (``scripts/setup.sh test``
installs them with apt-get when missing); skips with a message where they are
absent. Screenshots go to the test's temporary folder. The time from the end
of a stroke to the new path drawn is read from the page's Performance API
entries (``stroke-to-path``) and printed; with ``ASSOCVAE_BROWSER_TIMINGS=FILE``
it is also written there as JSON (``benchmarks/bench_serve.py --browser``
reads it). It is reported, not asserted: speed targets live in the benchmark.
"""

from __future__ import annotations

import base64
import json
import math
import os
import shutil
import statistics
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("fastapi", reason="the web app needs its extra: pip install 'assocvae[app]'")
pytest.importorskip("uvicorn", reason="the web app needs its extra: pip install 'assocvae[app]'")
pytest.importorskip("selenium", reason="the browser test needs selenium (the test extra)")

from app_support import LiveServer, model_path  # noqa: E402
from assocvae.app import MotionService, create_app  # noqa: E402
from assocvae.cem import quarter_mask  # noqa: E402

N_TIMED_LETTERS = 8


def _browser_paths():
    browser = next((p for p in map(shutil.which, ("chromium", "chromium-browser", "google-chrome")) if p), None)
    driver = shutil.which("chromedriver") or next(
        (p for p in ("/usr/lib/chromium/chromedriver",) if os.path.exists(p)), None
    )
    return browser, driver


@pytest.fixture(scope="module")
def server():
    with LiveServer(create_app(MotionService(model_path()))) as srv:
        yield srv


@pytest.fixture(scope="module")
def driver():
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    browser, chromedriver = _browser_paths()
    if not browser or not chromedriver:
        pytest.skip(
            "headless Chromium not available: Debian's chromium and chromium-driver are not installed "
            "(scripts/setup.sh test installs them: apt-get install chromium chromium-driver)"
        )
    opts = webdriver.ChromeOptions()
    opts.binary_location = browser
    for a in (
        "--headless=new",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-dev-shm-usage",
        "--window-size=1280,1400",
        "--force-device-scale-factor=1",
    ):
        opts.add_argument(a)
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    d = webdriver.Chrome(service=Service(executable_path=chromedriver), options=opts)
    d.set_script_timeout(30)
    yield d
    d.quit()


def _letter_points(kind: str, n: int = 36):
    """Offsets (px from the centre of the 360 px canvas) of one stroke."""
    t = np.linspace(0.0, 1.0, n)
    if kind == "o":
        a = 0.5 * np.pi + 1.9 * np.pi * t
        return np.stack([100 * np.cos(a), -120 * np.sin(a)], 1)
    if kind == "c":
        a = 0.25 * np.pi + 1.5 * np.pi * t
        return np.stack([105 * np.cos(a), -115 * np.sin(a)], 1)
    return np.stack([-60 + 130 * t, 90 - 40 * np.sin(np.pi * t)], 1)  # a stray arc


def _stroke(driver, element, points, pointer: str = "mouse"):
    from selenium.webdriver.common.actions import interaction
    from selenium.webdriver.common.actions.action_builder import ActionBuilder
    from selenium.webdriver.common.actions.pointer_input import PointerInput

    kind = {
        "mouse": interaction.POINTER_MOUSE,
        "pen": interaction.POINTER_PEN,
        "touch": interaction.POINTER_TOUCH,
    }[pointer]
    builder = ActionBuilder(driver, mouse=PointerInput(kind, pointer), duration=5)
    pa = builder.pointer_action
    x, y = (int(round(v)) for v in points[0])
    pa.move_to(element, x, y)
    pa.pointer_down()
    for px, py in points[1:]:
        pa.move_to(element, int(round(px)), int(round(py)))
    pa.pointer_up()
    builder.perform()


def _js(driver, expr):
    return driver.execute_script(f"return {expr};")


def _wait(driver, expr, timeout=30.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if _js(driver, expr):
            return
        time.sleep(0.02)
    status = _js(driver, "document.getElementById('status').textContent")
    raise AssertionError(f"timed out waiting for {expr}; the page says: {status}")


def _ink(driver, canvas_id):
    """Number of non-white pixels on a canvas."""
    return _js(
        driver,
        f"""(() => {{ const c = document.getElementById('{canvas_id}');
        const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data; let n = 0;
        for (let i = 0; i < d.length; i += 4) if (d[i] < 200 || d[i + 1] < 200 || d[i + 2] < 200) n++;
        return n; }})()""",
    )


def _png(driver) -> bytes:
    b64 = driver.execute_async_script(
        "const done = arguments[arguments.length - 1];window.assocvae.pngBase64().then(done);"
    )
    return base64.b64decode(b64)


def test_draw_see_the_motion_occlude_and_complete(server, driver, tmp_path):
    import httpx

    with httpx.Client(base_url=server.url, timeout=60) as api:
        _session(api, server, driver, tmp_path)


def _session(api, server, driver, tmp_path):
    from selenium.webdriver.common.by import By

    driver.get(server.url + "/")
    _wait(driver, "window.assocvae && window.assocvae.info !== null")
    pad = driver.find_element(By.ID, "pad")

    # an empty canvas: the page says so and sends nothing
    driver.find_element(By.ID, "undo").click()
    assert "draw something first" in driver.find_element(By.ID, "status").text.lower()

    # draw a letter with the mouse; the path shown equals the API's for the same image
    _stroke(driver, pad, _letter_points("o"))
    _wait(driver, "window.assocvae.drawCount >= 1")
    png = _png(driver)
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    ref = api.post("/api/motion", content=png, headers={"content-type": "image/png"}).json()
    shown = _js(driver, "window.assocvae.motion")
    for key in ("path", "q", "links", "image"):
        assert shown[key] == ref[key], key
    assert _ink(driver, "pen") > 300 and _ink(driver, "arm") > 300 and _ink(driver, "joints") > 300
    assert len(driver.find_element(By.ID, "timings").find_elements(By.TAG_NAME, "tr")) >= 2
    driver.save_screenshot(str(tmp_path / "1_letter.png"))

    # the 3-D views turn when dragged
    yaw = _js(driver, "window.assocvae.view.pen.yaw")
    _stroke(driver, driver.find_element(By.ID, "pen"), [(0, 0), (40, 0), (80, 10)])
    assert _js(driver, "window.assocvae.view.pen.yaw") != yaw and _ink(driver, "pen") > 300

    # a stray stroke with a stylus, then undo: back to the letter's motion
    _stroke(driver, pad, _letter_points("stray"), pointer="pen")
    _wait(driver, "window.assocvae.drawCount >= 2")
    assert _js(driver, "window.assocvae.motion.path") != ref["path"]
    driver.find_element(By.ID, "undo").click()
    _wait(driver, "window.assocvae.drawCount >= 3")
    assert _js(driver, "window.assocvae.motion.path") == ref["path"]

    # hide the top-right quarter: the completion shown equals the API's
    driver.find_element(By.CSS_SELECTOR, "[data-quarter='1']").click()
    _wait(driver, "window.assocvae.completionCount >= 1")
    body = {"image": base64.b64encode(png).decode(), "mask": quarter_mask(1).astype(int).tolist()}
    ref_c = api.post("/api/complete", json=body).json()
    done = _js(driver, "window.assocvae.completion")
    for key in ("path", "q", "recovered", "iteration_images"):
        assert done[key] == ref_c[key], key
    figures = driver.find_elements(By.CSS_SELECTOR, "#cem figure")
    assert len(figures) == 2 + len(ref_c["iteration_images"])
    driver.save_screenshot(str(tmp_path / "2_quarter_completed.png"))

    # drag a rectangle on the 28x28 input with the mouse: a second completion with that mask
    inp = driver.find_element(By.ID, "input")
    _stroke(driver, inp, [(-90, -90), (-40, -50), (10, -10)])
    _wait(driver, "window.assocvae.completionCount >= 2")
    mask = np.asarray(_js(driver, "Array.from(window.assocvae.mask)"))
    expected = np.ones((28, 28))
    expected[1:13, 1:16] = 0  # from cell (1, 1) to the cell under (108, 88) px of the 196 px canvas
    np.testing.assert_array_equal(mask.reshape(28, 28), expected)
    body = {"image": base64.b64encode(png).decode(), "mask": mask.astype(int).tolist()}
    assert _js(driver, "window.assocvae.completion.path") == api.post("/api/complete", json=body).json()["path"]
    driver.save_screenshot(str(tmp_path / "3_rectangle_completed.png"))
    driver.find_element(By.ID, "unhide").click()

    # timing: several letters, each one stroke (mouse and touch); the page measures stroke end -> path drawn
    for i in range(N_TIMED_LETTERS):
        driver.find_element(By.ID, "clear").click()
        n = _js(driver, "window.assocvae.drawCount")
        _stroke(driver, pad, _letter_points("oc"[i % 2]), pointer=("mouse", "touch")[i % 2])
        _wait(driver, f"window.assocvae.drawCount > {n}")
        time.sleep(0.05)  # let the next frame come (stroke-to-frame)
    driver.save_screenshot(str(tmp_path / "4_last_letter.png"))
    entries = _js(
        driver,
        "['stroke-to-path', 'stroke-to-frame', 'occlusion-to-completion'].map((n) => "
        "performance.getEntriesByName(n).map((e) => e.duration))",
    )
    names = ("stroke_to_path_ms", "stroke_to_frame_ms", "occlusion_to_completion_ms")
    figures = {k: v for k, v in zip(names, entries)}
    assert len(figures["stroke_to_path_ms"]) >= N_TIMED_LETTERS + 2
    assert all(math.isfinite(v) and v > 0 for v in figures["stroke_to_path_ms"])
    summary = {k: {"n": len(v), "median": statistics.median(v), "max": max(v)} for k, v in figures.items() if v}
    print("\nbrowser timings (ms):", json.dumps(summary))
    if os.environ.get("ASSOCVAE_BROWSER_TIMINGS"):
        Path(os.environ["ASSOCVAE_BROWSER_TIMINGS"]).write_text(json.dumps({"summary": summary, "raw": figures}))
    severe = [e for e in driver.get_log("browser") if e["level"] == "SEVERE"]
    assert not severe, severe
    assert len(list(tmp_path.glob("*.png"))) == 4
