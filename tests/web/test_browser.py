"""The teleop page in a real headless Chromium (Debian's ``chromium``, driven by
Playwright's Python API; WebGL through SwiftShader).

The page connects (its console says ``Connected!``), the robot is drawn (pixels that
change when the robot is hidden), the drawn robot moves when the target does, the
damping slider moved from the page reaches the server's solver, and a second tab sees
the same slider. Every wait is bounded; nothing asserts on time.
"""

from __future__ import annotations

import io
import os
import shutil
import time

import numpy as np
import pytest

pytestmark = pytest.mark.slow

pytest.importorskip("viser", reason="the teleop page needs viser (pip install viser)")
sync_api = pytest.importorskip(
    "playwright.sync_api", reason="no playwright module (pip install playwright)"
)
from PIL import Image  # noqa: E402

import qpik  # noqa: E402
from qpik.web.app import TeleopApp  # noqa: E402
from qpik.web.settings import scene_description  # noqa: E402

WAIT_MS = 30_000  # bound of every wait in the browser (SwiftShader renders slowly)
VIEWPORT = {"width": 1200, "height": 800}
# The 3D view without the control panel (right) and viser's notices (top left).
SCENE_CLIP = {"x": 0, "y": 160, "width": 850, "height": 640}
CHANGED = 20  # a pixel changed when a channel moved by more than this (0-255)
ROBOT_PIXELS = 2_000  # the UR5e covers ~30 000 pixels of the view; blank: 0


@pytest.fixture(scope="module")
def app():
    """The UR5e page on a free loopback port, controller and display running."""
    app = TeleopApp(scene_description("ur5e"), host="127.0.0.1", port=0).start()
    yield app
    app.stop(timeout=5.0)


def chromium() -> str:
    """Debian's chromium on PATH; missing, the tests skip — or fail where
    ``QPIK_REQUIRE_BROWSER`` is set (CI installs it and must not skip silently)."""
    path = shutil.which("chromium") or shutil.which("chromium-browser")
    if path is None:
        why = "no chromium executable on PATH (apt-get install chromium)"
        if os.environ.get("QPIK_REQUIRE_BROWSER"):
            pytest.fail(why)
        pytest.skip(why)
    return path


@pytest.fixture(scope="module")
def browser():
    executable = chromium()
    with sync_api.sync_playwright() as p:
        browser = p.chromium.launch(
            executable_path=executable,
            args=["--use-gl=swiftshader", "--enable-unsafe-swiftshader", "--no-sandbox"],
            timeout=WAIT_MS,
        )
        yield browser
        browser.close()


@pytest.fixture(scope="module")
def page(app, browser):
    """One tab on the page, shared by the tests (loading it is the slow part)."""
    page = open_page(browser, app.url)
    yield page
    page.close()


def open_page(browser, url: str):
    """A new tab on ``url``, returned once its console reported the websocket
    connected and the panel arrived over it."""
    page = browser.new_page(viewport=VIEWPORT)
    page.set_default_timeout(WAIT_MS)
    with page.expect_console_message(lambda m: m.text.startswith("Connected!"), timeout=WAIT_MS):
        page.goto(url, timeout=WAIT_MS)
    page.get_by_text("qpik teleop").wait_for(timeout=WAIT_MS)
    return page


def view(page) -> np.ndarray:
    """The 3D view as an (H, W, 3) int array."""
    png = page.screenshot(clip=SCENE_CLIP, timeout=WAIT_MS)
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=int)


def changed_pixels(a: np.ndarray, b: np.ndarray) -> int:
    return int(np.count_nonzero(np.abs(a - b).max(axis=2) > CHANGED))


def wait_for_view(page, reference: np.ndarray, at_least: int) -> tuple[np.ndarray, int]:
    """Screenshots until at least ``at_least`` pixels differ from ``reference`` (or
    the bound passes): the last one and its count."""
    deadline = time.monotonic() + WAIT_MS / 1e3
    while True:
        image = view(page)
        n = changed_pixels(image, reference)
        if n >= at_least or time.monotonic() > deadline:
            return image, n
        page.wait_for_timeout(200)


def wait_until(predicate, timeout_s: float = WAIT_MS / 1e3) -> bool:
    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            return False
        time.sleep(0.02)
    return True


def test_the_robot_is_drawn_and_follows_the_target(app, page):
    app.gizmo.visible = False  # only the robot (and its shadow) moves in the view
    with_robot = view(page)
    assert with_robot.std() > 1.0, "a blank canvas"
    app.drawing.visible = False
    without, n = wait_for_view(page, with_robot, ROBOT_PIXELS)
    assert n >= ROBOT_PIXELS, f"the robot covers only {n} pixels"
    app.drawing.visible = True
    before, _ = wait_for_view(page, without, n // 2)
    T = app.loop.tool_pose()
    T[:3, 3] += [0.0, 0.15, -0.1]  # m
    app.move_target(T)
    assert wait_until(lambda: app.loop.snapshot().position_error < 1e-3), app.loop.snapshot()
    _, moved = wait_for_view(page, before, ROBOT_PIXELS // 2)
    assert moved >= ROBOT_PIXELS // 2, f"only {moved} pixels changed after the target moved"
    app.gizmo.visible = True


def test_the_damping_slider_on_the_page_reaches_the_solver(app, browser, page):
    assert isinstance(app.loop.solver.damping, qpik.ConstantDamping)
    start = app.loop.solver.damping.lam
    slider = page.get_by_role("slider")
    slider.focus()
    for _ in range(5):  # 5 steps of 0.001
        slider.press("ArrowRight")
    expected = round(start + 0.005, 6)
    assert wait_until(lambda: app.loop.solver.damping.lam == pytest.approx(expected)), (
        app.loop.solver.damping
    )
    ticks = app.loop.ticks
    assert wait_until(lambda: app.loop.ticks > ticks + 10)  # still running on the new λ
    second = open_page(browser, app.url)  # another tab shows the same state
    other = second.get_by_role("slider")
    sync_api.expect(other).to_have_attribute("aria-valuenow", str(expected), timeout=WAIT_MS)
    second.close()


def test_a_bad_value_typed_on_the_page_is_refused_visibly(app, page):
    gain = page.get_by_label("gain K")
    gain.fill("-1")
    gain.press("Enter")
    sync_api.expect(page.get_by_text("rejected")).to_be_visible(timeout=WAIT_MS)
    sync_api.expect(gain).to_have_value("10", timeout=WAIT_MS)  # back to the running value
    assert app.loop.controller.tasks[app.loop.tool_name].gain == 10.0
    ticks = app.loop.ticks
    assert wait_until(lambda: app.loop.ticks > ticks + 10)  # the controller keeps running


def test_a_locked_tab_changes_nothing_until_it_gives_the_token(browser):
    """``TeleopApp(token=...)``: a new tab is told the page is locked; its slider press
    is put back (the page shows the running λ again) and the solver keeps its λ; after
    the tab enters the token, the same press reaches the solver."""
    app = TeleopApp(scene_description("ur5e"), host="127.0.0.1", port=0, token="s3cret")
    app.start()
    try:
        page = open_page(browser, app.url)
        sync_api.expect(page.get_by_text("locked")).to_be_visible(timeout=WAIT_MS)
        start = app.loop.solver.damping.lam
        slider = page.get_by_role("slider")
        slider.focus()
        slider.press("ArrowRight")
        sync_api.expect(slider).to_have_attribute("aria-valuenow", str(start), timeout=WAIT_MS)
        assert app.loop.solver.damping.lam == start
        # viser's text input is not tied to its label (``for`` names another id):
        # the input in the label's row.
        row = "//label[text()='access token']/ancestor::div[contains(@class, 'Flex-root')][1]"
        field = page.locator(f"xpath={row}//input")
        field.fill("s3cret")
        # The page may take the token as it is typed and remove the field: Enter goes to
        # whatever has the focus then.
        page.keyboard.press("Enter")
        sync_api.expect(page.get_by_text("unlocked")).to_be_visible(timeout=WAIT_MS)
        slider.focus()
        slider.press("ArrowRight")
        expected = round(start + 0.001, 6)
        assert wait_until(lambda: app.loop.solver.damping.lam == pytest.approx(expected))
        page.close()
    finally:
        app.stop(timeout=5.0)
