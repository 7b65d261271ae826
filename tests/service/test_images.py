"""Pictures and the map listing on the wire: ``render``, a map's ``image.png``, ``GET /maps``."""

from __future__ import annotations

import base64
import io
import json

import numpy as np
import pytest
from PIL import Image

import cpgm
from tests.service.conftest import StartService
from tests.support.app import ServiceHandle
from tests.support.bodies import plan_body, small_grid
from tests.support.checks import assert_error, strict_json
from tests.support.zenoh import zenoh_ask


def picture(png: bytes) -> np.ndarray:
    with Image.open(io.BytesIO(png)) as image:
        assert image.format == "PNG"
        return np.asarray(image.convert("RGB"))


def costmap_of_small_grid(radius: float = 0.05) -> cpgm.Cpgm:
    return cpgm.build_cpgm(
        cpgm.OccupancyMap.from_grid(small_grid(), 0.1), cpgm.Robot.circle(radius)
    )


def test_render_true_answers_the_cores_picture_of_the_plan(service: ServiceHandle) -> None:
    body = plan_body(robot={"radius": 0.05}, render=True)
    answer = service.ask("http", "plan", body)
    assert answer.status == 200, answer.body
    rendered = answer.body["render"]
    png = base64.b64decode(rendered["png"])
    assert picture(png).shape == (rendered["height"], rendered["width"], 3)
    # Exactly what the core draws for the same CPGM and path.
    cpgm_map = costmap_of_small_grid()
    result = cpgm.plan(cpgm_map, (0, 0), (5, 7))
    assert png == cpgm.render(cpgm_map, result, scale=rendered["scale"])
    assert rendered["layer"] == "zone"
    # Without render, no picture.
    assert "render" not in service.ask("http", "plan", plan_body()).body


def test_render_options_and_maps_pictures(service: ServiceHandle) -> None:
    body = {
        "map": {"grid": small_grid(), "resolution": 0.1},
        "robot": {"radius": 0.05},
        "render": {"layer": "probability", "legend": False, "max_size_px": 40},
    }
    answer = service.ask("zenoh", "maps", body)
    assert answer.ok, answer.body
    rendered = answer.body["render"]
    # A bare 6 x 8 map at 5 px per cell (the largest whole scale within 40 px).
    assert (rendered["width"], rendered["height"], rendered["scale"]) == (40, 30, 5.0)
    cpgm_map = costmap_of_small_grid()
    expected = cpgm.render(cpgm_map, layer="probability", legend=False, scale=5)
    assert base64.b64decode(rendered["png"]) == expected


def test_a_maps_image_is_the_cores_picture(service: ServiceHandle) -> None:
    built = service.ask("http", "maps", {"map": {"grid": small_grid(), "resolution": 0.1},
                                         "robot": {"radius": 0.05}})  # fmt: skip
    map_id, cpgm_id = built.body["map_id"], built.body["cpgm_id"]
    occupancy = service.client.get(f"/maps/{map_id}/image.png")
    assert occupancy.status_code == 200
    assert occupancy.headers["content-type"] == "image/png"
    occupancy_map = cpgm.OccupancyMap.from_grid(small_grid(), 0.1)
    assert occupancy.content == cpgm.render(occupancy_map, layer="occupancy", legend=False)
    zone = service.client.get(
        f"/maps/{map_id}/image.png", params={"layer": "zone", "cpgm_id": cpgm_id, "scale": 2}
    )
    assert zone.status_code == 200
    assert picture(zone.content).shape == (12, 16, 3)
    # The same picture over zenoh, with the query parameters as a JSON payload.
    assert service.session is not None
    key = f"cpgm/maps/{map_id}/image"
    payload = json.dumps({"layer": "zone", "cpgm_id": cpgm_id, "scale": 2}).encode()
    replies = list(service.session.get(key, payload=payload, timeout=30))
    assert len(replies) == 1
    assert replies[0].ok is not None
    assert str(replies[0].ok.encoding).startswith("image/png")
    assert replies[0].ok.payload.to_bytes() == zone.content


@pytest.mark.parametrize(
    ("query", "code", "status"),
    [
        ({"layer": "zone"}, "VALIDATION_ERROR", 422),  # a CPGM's layer needs its cpgm_id
        ({"layer": "zone", "cpgm_id": "0" * 64}, "MAP_NOT_FOUND", 404),
        ({"scale": "abc"}, "VALIDATION_ERROR", 422),
        ({"scale": 0.3}, "VALIDATION_ERROR", 422),  # neither n >= 1 nor 1/k
        ({"colour": "red"}, "VALIDATION_ERROR", 422),
    ],
)
def test_bad_picture_requests_say_why(
    service: ServiceHandle, query: dict[str, object], code: str, status: int
) -> None:
    built = service.ask("http", "maps", {"map": {"grid": small_grid(), "resolution": 0.1},
                                         "robot": {"radius": 0.0}})  # fmt: skip
    response = service.client.get(f"/maps/{built.body['map_id']}/image.png", params=query)
    assert response.status_code == status
    assert strict_json(response.content)["error"]["code"] == code


def test_the_listing_names_every_cached_map_and_its_cpgms(start_service: StartService) -> None:
    handle = start_service()
    assert handle.client.get("/maps").json() == {"maps": []}
    first = handle.ask("http", "maps", {"map": {"grid": small_grid(), "resolution": 0.1},
                                        "robot": {"radius": 0.0}})  # fmt: skip
    other = handle.ask("http", "maps", {"map_id": first.body["map_id"], "robot": {"radius": 0.1},
                                        "cpgm": {"mode": "zoned"}})  # fmt: skip
    listing = handle.client.get("/maps").json()
    assert listing == {
        "maps": [
            {
                "map_id": first.body["map_id"],
                "width": 8,
                "height": 6,
                "resolution": 0.1,
                "cpgms": [
                    {"cpgm_id": first.body["cpgm_id"], "inscribed_radius": 0.0,
                     "circumscribed_radius": 0.0, "mode": "exponential"},
                    {"cpgm_id": other.body["cpgm_id"], "inscribed_radius": 0.1,
                     "circumscribed_radius": 0.1, "mode": "zoned"},
                ],
            }
        ]
    }  # fmt: skip
    assert handle.session is not None
    assert zenoh_ask(handle.session, "cpgm/maps_list", None).body == listing


def test_the_listing_and_pictures_need_the_key_first(start_service: StartService) -> None:
    handle = start_service(api_key="k3y")
    assert_error(handle.ask_get("/maps"), "UNAUTHORIZED", 401)
    # The key is checked before the parameters: a bad id or scale still answers 401.
    assert_error(handle.ask_get(f"/maps/{'z' * 3}/image.png?scale=abc"), "UNAUTHORIZED", 401)
    keyed = handle.client.get("/maps", headers={"X-API-Key": "k3y"})
    assert keyed.status_code == 200
