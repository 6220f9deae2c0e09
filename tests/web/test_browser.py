"""The planning page in headless Chromium against a real server on 127.0.0.1.

The tests act through the UI (real clicks on the scene, keys in the panel, the file picker)
and judge what the page drew: the path's SVG points, the error next to its field, the robot
moving. ``window.uniplan`` is read only to wait for outcomes (a new plan, the end of the
animation) instead of sleeping.
"""

from __future__ import annotations

import json
import math
import shutil
import time
from collections.abc import Callable
from pathlib import Path

import pytest
from selenium import webdriver
from selenium.webdriver.common.action_chains import ActionChains
from selenium.webdriver.common.actions.action_builder import ActionBuilder
from selenium.webdriver.common.by import By
from selenium.webdriver.common.keys import Keys

from tests.web.conftest import API_KEY, console_errors, wait_for

pytestmark = pytest.mark.browser

Page = Callable[..., webdriver.Chrome]
SEED_WITH_DISC = {
    "start": {"x": 0, "y": 0, "theta": 0},
    "goal": {"x": 5, "y": 5, "theta": 0},
    "obstacles": [{"x": 2.5, "y": 2.5, "radius": 1.0}],
    "robot_radius": 0.2,
}


def wait_for_plan(browser: webdriver.Chrome, after: int = 0) -> dict:
    """Wait for a plan newer than plan number ``after``, with nothing pending; return it."""
    wait_for(
        browser,
        "window.uniplan && uniplan.planCount > arguments[0] && uniplan.state === 'idle'",
        20.0,
        after,
    )
    return browser.execute_script("return uniplan.plan;")


def drawn_path(browser: webdriver.Chrome) -> list[tuple[float, float]]:
    """The points of the plan's polyline, in metres (the SVG's world group is in metres)."""
    points = browser.find_element(By.ID, "plan-path").get_attribute("points")
    return [tuple(float(v) for v in pair.split(",")) for pair in points.split()]


def click_scene(browser: webdriver.Chrome, x: float, y: float) -> None:
    """A real mouse click at world point (x, y) of the scene."""
    where = browser.execute_script(
        "return uniplan.worldToClient(arguments[0], arguments[1]);", x, y
    )
    actions = ActionBuilder(browser)
    actions.pointer_action.move_to_location(round(where["x"]), round(where["y"]))
    actions.pointer_action.click()
    actions.perform()


def drag_on_scene(
    browser: webdriver.Chrome, start: tuple[float, float], end: tuple[float, float]
) -> None:
    """Press the mouse at client point ``start``, move in steps to ``end``, release."""
    actions = ActionBuilder(browser)
    pointer = actions.pointer_action
    pointer.move_to_location(round(start[0]), round(start[1]))
    pointer.pointer_down()
    for k in range(1, 6):
        f = k / 5
        pointer.move_to_location(
            round(start[0] + f * (end[0] - start[0])), round(start[1] + f * (end[1] - start[1]))
        )
    pointer.pointer_up()
    actions.perform()


def client_point(browser: webdriver.Chrome, x: float, y: float) -> tuple[float, float]:
    where = browser.execute_script(
        "return uniplan.worldToClient(arguments[0], arguments[1]);", x, y
    )
    return where["x"], where["y"]


def type_into(browser: webdriver.Chrome, field: str, text: str) -> None:
    """Focus a panel field by keyboard, replace its value, and leave it with Tab."""
    box = browser.find_element(By.CSS_SELECTOR, f'#panel [data-field="{field}"]')
    box.click()
    box.send_keys(Keys.CONTROL, "a")
    box.send_keys(text, Keys.TAB)


def remove_the_default_disc(browser: webdriver.Chrome) -> dict:
    """Delete the exam's disc the page opens with (its table row's button); the new plan."""
    wait_for_plan(browser)
    count = browser.execute_script("return uniplan.planCount;")
    browser.find_element(By.CSS_SELECTOR, '[aria-label="delete disc 0"]').click()
    plan = wait_for_plan(browser, count)
    assert browser.execute_script("return uniplan.scene.obstacles;") == []
    return plan


def test_page_loads_and_plans_with_no_console_errors(page: Page):
    browser = page()
    plan = wait_for_plan(browser)
    assert plan["status"] == "optimal"
    assert len(drawn_path(browser)) == len(plan["trajectory"]["x"])
    summary = browser.find_element(By.ID, "summary").text
    assert "optimal" in summary and "final time" in summary and "solve" in summary
    assert browser.find_elements(By.CSS_SELECTOR, "#profile-v polyline.curve")
    assert browser.find_elements(By.CSS_SELECTOR, "#profile-omega polyline.curve")
    assert console_errors(browser) == []


def test_a_disc_clicked_between_start_and_goal_is_planned_around(page: Page):
    browser = page()
    remove_the_default_disc(browser)
    before = drawn_path(browser)
    count = browser.execute_script("return uniplan.planCount;")

    click_scene(browser, 2.5, 2.5)  # between (0, 0) and (5, 5)

    plan = wait_for_plan(browser, count)
    scene = browser.execute_script("return uniplan.scene;")
    assert len(scene["obstacles"]) == 1, "the click did not add a disc"
    inflated = browser.find_element(By.CSS_SELECTOR, "#discs circle.inflated")
    cx, cy, r = (float(inflated.get_attribute(a)) for a in ("cx", "cy", "r"))
    assert math.hypot(cx - 2.5, cy - 2.5) < 0.05
    assert r == scene["obstacles"][0]["radius"] + scene["robot_radius"]
    # The path drawn before the disc ran through where the disc now is; the new one keeps out.
    assert min(math.hypot(x - cx, y - cy) for x, y in before) < r
    after = drawn_path(browser)
    assert len(after) == len(plan["trajectory"]["x"])
    assert min(math.hypot(x - cx, y - cy) for x, y in after) >= r - 1e-6
    # ... by going around it: well off the straight line from start to goal.
    assert max(abs(x - y) / math.sqrt(2) for x, y in after) > 0.5 * r
    assert plan["status"] in ("optimal", "feasible")
    assert plan["clearance"]["certified_lower_bound"] >= 0
    assert console_errors(browser) == []


def test_discs_and_poses_are_edited_by_dragging_and_deleted_by_key(page: Page):
    browser = page()
    remove_the_default_disc(browser)
    click_scene(browser, 3.5, 1.0)
    wait_for(browser, "uniplan.scene.obstacles.length === 1")
    disc = browser.execute_script("return uniplan.scene.obstacles[0];")
    assert math.hypot(disc["x"] - 3.5, disc["y"] - 1.0) < 0.05

    drag_on_scene(browser, client_point(browser, 3.5, 1.0), client_point(browser, 1.0, 3.0))
    moved = browser.execute_script("return uniplan.scene.obstacles[0];")
    assert (
        math.hypot(moved["x"] - 1.0 - (disc["x"] - 3.5), moved["y"] - 3.0 - (disc["y"] - 1.0))
        < 0.05
    )
    assert moved["radius"] == disc["radius"]

    rim = (moved["x"] + moved["radius"], moved["y"])
    drag_on_scene(browser, client_point(browser, *rim), client_point(browser, rim[0] + 0.5, rim[1]))
    resized = browser.execute_script("return uniplan.scene.obstacles[0];")
    assert abs(resized["radius"] - (moved["radius"] + 0.5)) < 0.05
    assert browser.find_element(By.CSS_SELECTOR, '[data-field="obstacles.0.radius"]').get_attribute(
        "value"
    ) == str(resized["radius"])

    sx, sy = client_point(browser, 0.0, 0.0)  # the start's heading knob is 42 px ahead of it
    drag_on_scene(browser, (sx + 42, sy), (sx, sy - 42))  # up the screen: +y, 90 degrees
    theta = browser.execute_script("return uniplan.scene.start.theta;")
    assert abs(theta - math.pi / 2) < 0.05
    drag_on_scene(browser, (sx, sy), client_point(browser, -1.0, 0.5))
    start = browser.execute_script("return uniplan.scene.start;")
    assert math.hypot(start["x"] + 1.0, start["y"] - 0.5) < 0.05

    count = browser.execute_script("return uniplan.planCount;")
    browser.find_element(By.TAG_NAME, "body").send_keys(Keys.DELETE)  # the disc is selected
    wait_for(browser, "uniplan.scene.obstacles.length === 0")
    plan = wait_for_plan(browser, count)
    assert (plan["trajectory"]["x"][0], plan["trajectory"]["y"][0]) == (start["x"], start["y"])
    assert console_errors(browser) == []


def test_an_invalid_scene_shows_the_error_at_its_field_and_keeps_the_last_plan(page: Page):
    browser = page()
    remove_the_default_disc(browser)
    count = browser.execute_script("return uniplan.planCount;")
    browser.find_element(By.ID, "add-disc").click()  # a disc at the midpoint (2.5, 2.5)
    wait_for_plan(browser, count)

    type_into(browser, "start.x", "2.4")
    type_into(browser, "start.y", "2.3")  # inside the disc

    wait_for(browser, "uniplan.state === 'error'")
    message = browser.find_element(By.CSS_SELECTOR, '[data-error-for="start"]')
    assert "inside obstacle 0" in message.text
    # Shown next to the field it names: inside the Start fieldset.
    fieldset = browser.find_element(By.CSS_SELECTOR, 'fieldset[data-field="start"]')
    assert message.find_element(By.XPATH, "./ancestor::fieldset") == fieldset
    assert "invalid" in fieldset.get_attribute("class")
    assert "bad" in browser.find_element(By.ID, "pose-start").get_attribute("class")
    disc = browser.find_element(By.CSS_SELECTOR, '#discs g[data-index="0"]')
    assert "bad" in disc.get_attribute("class")  # the disc the message names, on the scene
    # The page does not go blank: the last good plan stays drawn, dimmed.
    path = browser.find_element(By.ID, "plan-path")
    assert "stale" in path.get_attribute("class")
    last = browser.execute_script("return uniplan.plan.trajectory;")
    assert drawn_path(browser) == list(zip(last["x"], last["y"], strict=True))
    assert (last["x"][0], last["y"][0]) != (2.4, 2.3)
    assert browser.execute_script("return uniplan.scene.obstacles;") == [
        {"x": 2.5, "y": 2.5, "radius": 0.6}
    ]

    count = browser.execute_script("return uniplan.planCount;")
    type_into(browser, "start.y", "0")
    plan = wait_for_plan(browser, count)
    assert (plan["trajectory"]["x"][0], plan["trajectory"]["y"][0]) == (2.4, 0.0)
    assert browser.find_elements(By.CSS_SELECTOR, ".field-error") == []
    assert "stale" not in browser.find_element(By.ID, "plan-path").get_attribute("class")


def test_the_method_is_chosen_by_keyboard_and_the_cubic_needs_a_final_time(page: Page):
    browser = page()
    wait_for_plan(browser)
    method = browser.find_element(By.CSS_SELECTOR, 'select[data-field="method"]')
    browser.find_element(By.CSS_SELECTOR, '[data-field="robot_radius"]').click()
    ActionChains(browser).send_keys(Keys.TAB).perform()  # robot radius -> method
    assert browser.switch_to.active_element == method
    ActionChains(browser).send_keys(Keys.ARROW_DOWN).perform()  # optimal -> cubic
    wait_for(browser, "uniplan.state === 'error'")
    message = browser.find_element(By.CSS_SELECTOR, '[data-error-for="final_time"]')
    assert "needs a final_time" in message.text

    count = browser.execute_script("return uniplan.planCount;")
    type_into(browser, "final_time", "8")
    plan = wait_for_plan(browser, count)
    assert plan["method"] == "cubic" and plan["final_time"] == 8
    assert browser.find_elements(By.CSS_SELECTOR, ".field-error") == []


def test_the_api_key_field_is_sent_and_a_wrong_key_is_shown_there(page: Page):
    browser = page(api_key=None)
    wait_for(browser, "uniplan.state === 'error'")
    message = browser.find_element(By.CSS_SELECTOR, '[data-error-for="api_key"]')
    assert "X-API-Key" in message.text
    browser.find_element(By.ID, "api-key").send_keys(API_KEY)
    wait_for_plan(browser)
    assert browser.find_elements(By.CSS_SELECTOR, ".field-error") == []
    stored = browser.execute_script("return localStorage.getItem('uniplan.apiKey');")
    assert stored == API_KEY


def test_the_rollout_animates_the_robot_and_shows_the_metrics(page: Page):
    browser = page()
    wait_for_plan(browser)
    type_into(browser, "controller.epsilon", "0")
    browser.find_element(By.ID, "run-rollout").click()
    message = wait_for(browser, "document.querySelector('[data-error-for=\"controller.epsilon\"]')")
    assert "greater than 0" in message.text
    assert message.find_element(By.XPATH, "..").text.startswith("ε (m)")  # at its field

    type_into(browser, "controller.epsilon", "0.1")
    type_into(browser, "initial_error.x", "-0.4")
    browser.find_element(By.ID, "run-rollout").click()

    wait_for(browser, "uniplan.animation.running && uniplan.animation.progress > 0")
    robot = browser.find_element(By.ID, "robot")
    first = robot.get_attribute("transform")
    positions = {first}
    deadline = time.monotonic() + 10
    while browser.execute_script("return uniplan.animation.running;"):
        positions.add(robot.get_attribute("transform"))
        assert time.monotonic() < deadline, "the animation did not end"
        time.sleep(0.1)
    assert len(positions) >= 5, "the robot did not move"
    assert browser.find_elements(By.CSS_SELECTOR, ".field-error") == []
    assert "stale" not in browser.find_element(By.ID, "plan-path").get_attribute("class")
    assert browser.find_element(By.ID, "scene").get_attribute("data-anim-progress") == "1.000"
    # It ends near the goal, and the drawn track has many points.
    end = browser.execute_script("return uniplan.animation;")
    assert math.hypot(end["x"] - 5, end["y"] - 5) < 0.1
    tracked = browser.find_element(By.ID, "tracked-path").get_attribute("points").split()
    assert len(tracked) > 50
    max_error = browser.find_element(By.CSS_SELECTOR, '[data-metric="max_position_error"]')
    value = float(max_error.text.split()[0])
    rollout = browser.execute_script("return uniplan.rollout;")
    assert value == round(rollout["metrics"]["max_position_error"], 3) and value >= 0.3


def test_problem_loaded_from_json_and_exports_and_screenshot(
    page: Page, tmp_path: Path, downloads: Path, artifacts: Path
):
    browser = page()
    wait_for_plan(browser)
    broken = tmp_path / "broken.json"
    broken.write_text('{"start": {"x": 0, "y": 0}, "goal": {"x": 5}}')
    browser.find_element(By.ID, "load-problem").send_keys(str(broken))
    message = wait_for(browser, "document.querySelector('[data-error-for=\"load\"]')")
    assert "goal needs numbers x and y" in message.text
    assert browser.find_element(By.ID, "plan-path").get_attribute("points")  # still drawn

    count = browser.execute_script("return uniplan.planCount;")
    problem_file = tmp_path / "seed.json"
    problem_file.write_text(json.dumps(SEED_WITH_DISC))
    browser.find_element(By.ID, "load-problem").send_keys(str(problem_file))
    plan = wait_for_plan(browser, count)
    scene = browser.execute_script("return uniplan.scene;")
    assert scene["obstacles"] == SEED_WITH_DISC["obstacles"]
    assert plan["status"] == "optimal"
    cubic = wait_for(browser, "uniplan.cubicPlan")
    assert cubic["final_time"] == plan["final_time"]
    cubic_text = browser.find_element(By.ID, "cubic-numbers").text
    assert "heading error 45.0°" in cubic_text

    buttons = (
        "download-problem",
        "download-problem-csv",
        "download-plan-json",
        "download-plan-csv",
    )
    for button in buttons:
        browser.find_element(By.ID, button).click()
    names = ("uniplan-problem.json", "uniplan-problem.csv", "uniplan-plan.json", "uniplan-plan.csv")
    files = {name: downloads / name for name in names}
    deadline = time.monotonic() + 10
    while not all(f.exists() for f in files.values()):
        assert time.monotonic() < deadline, f"downloads missing: {list(downloads.iterdir())}"
        time.sleep(0.1)
    time.sleep(0.2)  # the browser renames the file when complete
    assert json.loads(files["uniplan-problem.json"].read_text()) == scene
    assert json.loads(files["uniplan-plan.json"].read_text())["final_time"] == plan["final_time"]
    rows = [line.split(",") for line in files["uniplan-problem.csv"].read_text().splitlines()]
    assert rows[0] == ["kind", "x", "y", "theta", "v", "radius"]
    by_kind = {row[0]: row for row in rows[1:] if row[0] != "obstacle"}
    for kind in ("start", "goal"):
        pose = scene[kind]
        assert [float(v) for v in by_kind[kind][1:5]] == [
            pose["x"], pose["y"], pose.get("theta", 0), pose.get("v", 0),
        ]  # fmt: skip
    discs = [[float(v) for v in (r[1], r[2], r[5])] for r in rows[1:] if r[0] == "obstacle"]
    assert discs == [[d["x"], d["y"], d["radius"]] for d in scene["obstacles"]]
    assert float(by_kind["robot"][5]) == scene.get("robot_radius", 0)
    csv_lines = files["uniplan-plan.csv"].read_text().splitlines()
    assert csv_lines[0] == "t,x,y,theta,v,omega"
    assert len(csv_lines) == 1 + len(plan["trajectory"]["t"])

    browser.find_element(By.ID, "run-rollout").click()
    wait_for(browser, "uniplan.animation.progress === 1", 15.0)
    browser.execute_script("document.getElementById('panel').scrollTop = 0;")
    shot = tmp_path / "page.png"
    assert browser.save_screenshot(str(shot))
    assert shot.stat().st_size > 20_000
    shutil.copy(shot, artifacts / "page.png")
    assert console_errors(browser) == []
