"""The viewer on a named map in a real Chromium: a drawn rectangle or polygon is one update,
and the path it shows afterwards is the one the API plans on the new version."""

from __future__ import annotations

import numpy as np

import cpgm
from tests.viewer.browser import View, Viewer, check_path_pixels
from tests.viewer.conftest import Api, OpenViewer

HEIGHT, WIDTH, RESOLUTION = 40, 60, 0.1
START, GOAL = (5, 5), (5, 50)


def corner(viewer: Viewer, col: int, row: int) -> tuple[float, float]:
    """Where on the page (CSS px) the grid corner (col, row) is drawn."""
    box = viewer.page.locator("#map-a").bounding_box()
    assert box is not None
    view: View = viewer.view()
    return box["x"] + (view.bx + col * view.z) / view.dpr, box["y"] + (
        view.by - row * view.z
    ) / view.dpr


def keep(api: Api, name: str) -> str:
    answer = api.ok(
        "/maps",
        {
            "map": {"grid": np.zeros((HEIGHT, WIDTH), np.int8).tolist(), "resolution": RESOLUTION},
            "name": name,
            "robot": {"radius": 0.3},
        },
    )
    map_id: str = answer["map_id"]
    return map_id


def test_a_rectangle_drawn_on_a_named_map_changes_the_path_to_the_apis(
    open_viewer: OpenViewer, api: Api
) -> None:
    first = keep(api, "viewer-floor")
    viewer = open_viewer(
        f"#name=viewer-floor&start=c{START[0]},{START[1]}&goal=c{GOAL[0]},{GOAL[1]}"
    )
    viewer.idle()
    before = viewer.last_answer("/plan")
    assert before["map_id"] == first
    assert "viewer-floor, version 1." in viewer.text("#live-summary")
    assert "name=viewer-floor" in viewer.fragment()

    # A wall across the path: columns 28..31, rows 0..14, dragged corner to corner.
    viewer.page.check("#tool-rectangle")
    viewer.drag(corner(viewer, 28, 0), corner(viewer, 32, 15))
    update = viewer.last_body("/maps/viewer-floor/updates")
    assert update["base_version"] == 1
    assert update["patches"][0]["value"] == "occupied"
    answer = viewer.last_answer("/maps/viewer-floor/updates")
    assert (answer["version"], answer["changed_cells"]) == (2, 4 * 15)
    assert answer["changed_bbox"] == {"x": 28, "y": 0, "width": 4, "height": 15}
    assert "version 2. Last update: 60 cells changed" in viewer.text("#live-summary")

    # The page replanned on the new version: what the API plans there, around the wall.
    shown = viewer.last_answer("/plan")
    assert shown["map_id"] == answer["map_id"]
    by_name = {**viewer.last_body("/plan"), "map_name": "viewer-floor"}
    del by_name["map_id"]
    own = api.ok("/plan", by_name)
    assert own["map_version"] == 2
    assert shown["path"]["cells"] == own["path"]["cells"]
    assert shown["path"]["cells"] != before["path"]["cells"]
    grid = np.zeros((HEIGHT, WIDTH), np.int8)
    grid[0:15, 28:32] = 1
    cpgm_map = cpgm.build_cpgm(
        cpgm.OccupancyMap.from_grid(grid, RESOLUTION), cpgm.Robot.circle(0.3)
    )
    assert own["map_id"] == cpgm_map.map.map_id
    check_path_pixels(viewer, own["path"]["cells"])

    # A polygon of free space over the wall's lower half opens the way again.
    viewer.page.check("#tool-polygon")
    viewer.page.check("#value-free")
    for col, row in ((27, 0), (33, 0), (33, 10), (27, 10)):
        x, y = corner(viewer, col, row)
        viewer.page.mouse.click(x, y)
    viewer.page.keyboard.press("Enter")
    viewer.idle()
    freed = viewer.last_answer("/maps/viewer-floor/updates")
    assert freed["version"] == 3
    assert freed["changed_cells"] == 4 * 10
    final = viewer.last_answer("/plan")
    del by_name["planner"]  # the same body again, now on version 3
    again = api.ok("/plan", {**by_name, "planner": viewer.last_body("/plan")["planner"]})
    assert (again["map_version"], final["map_id"]) == (3, again["map_id"])
    assert final["path"]["cells"] == again["path"]["cells"]
