"""The page at 1400x900, in headless Chromium: what is in view, what the scene's legend and
banner say, and how the path's headings are drawn (issue 15's "first ten minutes")."""

from __future__ import annotations

import math
from collections.abc import Callable

import pytest
from selenium import webdriver
from selenium.webdriver.common.actions.action_builder import ActionBuilder
from selenium.webdriver.common.by import By

from tests.web.conftest import console_errors, wait_for
from tests.web.test_browser import client_point, remove_the_default_disc, wait_for_plan

pytestmark = pytest.mark.browser

Page = Callable[..., webdriver.Chrome]
EXAM_DISC = {"x": 2.5, "y": 2.5, "radius": 1}


def box(browser: webdriver.Chrome, selector: str) -> dict:
    return browser.execute_script(
        "const r = document.querySelector(arguments[0]).getBoundingClientRect();"
        "return {top: r.top, bottom: r.bottom, left: r.left, right: r.right};",
        selector,
    )


def legend(browser: webdriver.Chrome) -> list[str]:
    return [t.text for t in browser.find_elements(By.CSS_SELECTOR, "svg#scene .legend text")]


def run_rollout(browser: webdriver.Chrome) -> None:
    browser.find_element(By.ID, "run-rollout").click()
    wait_for(browser, "uniplan.animation.progress === 1", 15.0)


def test_the_page_opens_with_the_exams_disc_and_plans_round_it(page: Page):
    browser = page()
    plan = wait_for_plan(browser)
    assert browser.execute_script("return uniplan.scene.obstacles;") == [EXAM_DISC]
    assert plan["status"] == "optimal"
    radius = EXAM_DISC["radius"] + browser.execute_script("return uniplan.scene.robot_radius;")
    points = browser.find_element(By.ID, "plan-path").get_attribute("points").split()
    gaps = [math.hypot(float(p.split(",")[0]) - 2.5, float(p.split(",")[1]) - 2.5) for p in points]
    assert min(gaps) >= radius - 1e-6
    assert console_errors(browser) == []


def test_run_rollout_and_the_charts_are_in_view_at_1400x900(page: Page):
    browser = page()
    wait_for_plan(browser)
    run_rollout(browser)  # the metrics add lines to the banner
    height = browser.execute_script("return window.innerHeight;")
    width = browser.execute_script("return window.innerWidth;")
    assert width == 1400 and 700 <= height <= 900  # the window's viewport
    assert browser.execute_script("return document.documentElement.scrollHeight;") <= height
    button = box(browser, "#run-rollout")
    assert browser.execute_script("return document.getElementById('panel').scrollTop;") == 0
    assert button["bottom"] <= height, "Run rollout is below the fold"
    for chart in ("#profile-v", "#profile-omega", "#scene"):
        assert box(browser, chart)["bottom"] <= height, f"{chart} is below the fold"


def test_the_banner_grows_with_its_text_and_clips_nothing(page: Page):
    browser = page()
    wait_for_plan(browser)
    before = box(browser, "#summary")
    run_rollout(browser)
    after = box(browser, "#summary")
    assert after["bottom"] - after["top"] > before["bottom"] - before["top"]  # metrics added
    clipped = browser.execute_script(
        "const s = document.getElementById('summary'); return s.scrollHeight - s.clientHeight;"
    )
    assert clipped <= 1
    metrics = box(browser, "#metrics")
    assert metrics["bottom"] <= after["bottom"]
    assert box(browser, "#scene")["top"] >= after["bottom"]  # pushed down, not overlapped


def test_the_banner_keeps_its_height_while_a_drag_is_under_way(page: Page):
    browser = page()
    wait_for_plan(browser)
    run_rollout(browser)
    held = box(browser, "#summary")
    x, y = client_point(browser, 5.0, 5.0)  # the goal
    press = ActionBuilder(browser)
    press.pointer_action.move_to_location(round(x), round(y)).pointer_down()
    press.pointer_action.move_to_location(round(x) + 20, round(y))
    press.perform()
    wait_for(browser, "uniplan.state === 'idle' && uniplan.rollout === null")  # a new plan
    during = box(browser, "#summary")
    assert during["bottom"] - during["top"] == pytest.approx(held["bottom"] - held["top"], abs=1)
    release = ActionBuilder(browser)
    release.pointer_action.pointer_up()
    release.perform()
    wait_for(browser, "document.getElementById('summary').style.minHeight === ''")
    after = box(browser, "#summary")
    assert after["bottom"] - after["top"] < held["bottom"] - held["top"]  # metrics gone


def test_the_legend_lists_only_what_is_drawn(page: Page):
    browser = page()
    wait_for_plan(browser)
    entries = legend(browser)
    assert entries[:4] == [
        "plan (arrows: heading)",
        "cubic baseline",
        "disc",
        "disc + robot radius",
    ]
    assert "tracked robot" not in entries
    run_rollout(browser)
    assert "tracked robot" in legend(browser)
    remove_the_default_disc(browser)  # a new plan also clears the rollout
    entries = legend(browser)
    assert not {"disc", "disc + robot radius", "tracked robot"} & set(entries)
    browser.find_element(By.ID, "overlay-cubic").click()
    count = browser.execute_script("return uniplan.planCount;")
    wait_for_plan(browser, count)
    assert "cubic baseline" not in legend(browser)


def test_the_legend_says_the_end_circles_are_the_robots_size(page: Page):
    browser = page()
    wait_for_plan(browser)
    (note,) = [e for e in legend(browser) if e.startswith("start, goal")]
    assert note == "start, goal: the robot's size (r 0.2 m)"
    body = browser.find_element(By.CSS_SELECTOR, "#pose-start circle.body")
    assert float(body.get_attribute("r")) == pytest.approx(0.2)
    # A robot too small to see is drawn larger, and the note says so.
    radius = browser.find_element(By.CSS_SELECTOR, '[data-field="robot_radius"]')
    radius.clear()
    count = browser.execute_script("return uniplan.planCount;")
    radius.send_keys("0.01")
    wait_for_plan(browser, count)
    (note,) = [e for e in legend(browser) if e.startswith("start, goal")]
    assert note == "start, goal (robot r 0.01 m, drawn larger)"
    body = browser.find_element(By.CSS_SELECTOR, "#pose-start circle.body")  # redrawn
    assert float(body.get_attribute("r")) > 0.01


def test_headings_are_sparse_arrowheads_along_the_path(page: Page):
    browser = page()
    plan = wait_for_plan(browser)
    arrows = browser.find_elements(By.CSS_SELECTOR, "#heading-arrows path")
    assert not browser.find_elements(By.CSS_SELECTOR, "#heading-arrows line")  # no ticks
    tr = plan["trajectory"]
    length_m = sum(
        math.hypot(tr["x"][i + 1] - tr["x"][i], tr["y"][i + 1] - tr["y"][i])
        for i in range(len(tr["x"]) - 1)
    )
    (x0, _), (x1, _) = client_point(browser, 0, 0), client_point(browser, 1, 0)
    length_px = length_m * (x1 - x0)
    assert abs(len(arrows) - length_px / 80) <= 1.5  # one every 80 px
    # Each points along the heading: its tip is ahead of the path point it sits on.
    for arrow in arrows:
        tip, left, base, right = (
            tuple(float(v) for v in part.strip("MLZ ").split(","))
            for part in arrow.get_attribute("d").replace("Z", "").split("L")
        )
        i = min(
            range(len(tr["x"])),
            key=lambda k: math.hypot(tr["x"][k] - base[0], tr["y"][k] - base[1]),
        )
        heading = math.atan2(tip[1] - base[1], tip[0] - base[0])
        gap = math.remainder(heading - tr["theta"][i], math.tau)
        assert abs(gap) < 1e-6
        assert math.dist(left, base) == pytest.approx(math.dist(right, base), rel=1e-6)
