"""Issue 18's table (the second round: pictures, map files, zenoh attachments), one test per
row, each against a real ``cpgm serve`` on 127.0.0.1: what was sent, and the bound that
now holds (status, code, time and memory, as in :mod:`tests.reliability.test_table`).

Where a row's point is long work, the work is long by construction: a picture whose
own time is measured first in this run (the deadline is a quarter of it), a plan that
searches for minutes (:func:`tests.support.bodies.long_plan`), or a worker that never
ends (:mod:`tests.reliability.stalled_serve`).
"""

from __future__ import annotations

import base64
import contextlib
import gzip
import io
import itertools
import json
import signal
import socket
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import numpy as np
import pytest
import zenoh
from cpgm_client import zenoh_config
from PIL import Image

import cpgm
from service import models
from service.server import EXIT_WORKER_BUSY
from tests.reliability.stalled_serve import STALL_SHAPE
from tests.reliability.support import HealthProbe, Memory, live_service
from tests.support.bodies import long_plan, open_map, ros_map
from tests.support.checks import metric_value, valid
from tests.support.live import LiveServer
from tests.support.net import wait_until
from tests.support.zenoh import wait_for_queryable

MIB = 1 << 20
RSS_NOISE = 48 * MIB
"""Allocator and interpreter noise allowed on top of a bound (as in test_table)."""
HEALTHZ_P99_S = 0.050
ROBOT = {"radius": 0.0}


def error(response: httpx.Response) -> dict[str, Any]:
    assert response.headers["content-type"].startswith("application/json"), response.text[:200]
    detail: dict[str, Any] = response.json()["error"]
    return detail


def upload(
    server: LiveServer, files: dict[str, bytes], request: dict[str, Any] | None = None
) -> httpx.Response:
    """``POST /maps`` of map files as multipart parts, with the JSON ``request`` part."""
    parts: dict[str, Any] = {name: (name, data) for name, data in files.items()}
    parts["request"] = (None, json.dumps(request or {"robot": ROBOT}), "application/json")
    return server.http.post("/maps", files=parts, timeout=120)


def pgm(width: int, height: int, value: int = 254) -> bytes:
    return f"P5\n{width} {height}\n255\n".encode() + bytes([value]) * (width * height)


def map_yaml(**fields: object) -> bytes:
    fields = {"image": "map.pgm", "resolution": 0.05, "origin": "[0.0, 0.0, 0.0]", **fields}
    return "".join(f"{key}: {value}\n" for key, value in fields.items()).encode()


def cached_map(server: LiveServer, grid: list[list[int]] | np.ndarray) -> str:
    spec = ros_map(np.asarray(grid))
    answer = server.http.post("/maps", json={"map": spec, "robot": ROBOT}, timeout=120)
    assert answer.status_code == 200, answer.text[:300]
    return str(answer.json()["map_id"])


def small_plan() -> dict[str, Any]:
    return {
        "map": {"grid": [[0] * 8 for _ in range(8)], "resolution": 0.05},
        "robot": ROBOT,
        "start": {"cell": [0, 0]},
        "goal": {"cell": [7, 7]},
    }


def png_size(png: bytes) -> tuple[int, int]:
    with Image.open(io.BytesIO(png)) as picture:
        assert picture.format == "PNG"
        return picture.size


# ------------------------------------------------- 1: a picture's scale and deadline
NOISE_SIDE = 128
PICTURE_SCALE = 64  # 128 cells x 64 = 8192 px a side: the largest picture there is


def noise(side: int, seed: int = 18) -> np.ndarray:
    """Obstacles at random (but cell [0, 0]): every band of a picture of it is different."""
    grid = (np.random.default_rng(seed).random((side, side)) < 0.3).astype(np.int8)
    grid[0, 0] = 0
    return grid


def admitted(server: LiveServer) -> float:
    """Requests running or queued now (``cpgm_pool_admitted``)."""
    return metric_value(server.get("/metrics").text, "cpgm_pool_admitted")


def log_line(server: LiveServer, request_id: str) -> dict[str, Any]:
    """The request's log line, once it is written."""

    def line() -> dict[str, Any] | None:
        for record in server.log_records():
            if record.get("request_id") == request_id and record.get("logger") == "cpgm.request":
                return record
        return None

    wait_until(lambda: line() is not None, 30, f"the log line of {request_id}")
    found = line()
    assert found is not None
    return found


def test_row_1_a_tiny_scale_is_one_pixel_at_once(tmp_path: Path) -> None:
    with live_service(tmp_path, CPGM_API_KEY="key") as server:
        server.http.headers["X-API-Key"] = "key"
        map_id = cached_map(server, [[0, 1], [0, 0]])
        memory = Memory(server.process.pid)
        for scale in ("1e-300", "1e-6", "5e-324", "0.001"):
            started = time.perf_counter()
            answer = server.get(f"/maps/{map_id}/image.png?scale={scale}")
            elapsed = time.perf_counter() - started
            assert answer.status_code == 200, (scale, answer.text[:200])
            assert png_size(answer.content) == (1, 1)
            assert elapsed < 2.0, (scale, elapsed)  # was: never (1e-300), 3.4 s (1e-6)
        assert server.http.post("/plan", json=small_plan()).status_code == 200
        assert server.get("/readyz").status_code == 200
        assert memory.peak_growth() <= RSS_NOISE
        assert server.stop() == 0


def test_row_1_a_picture_stops_at_its_deadline_and_when_its_caller_goes(tmp_path: Path) -> None:
    # The picture's own time, measured here first: the service's deadline is a quarter of it.
    cpgm_map = cpgm.build_cpgm(cpgm.OccupancyMap.from_grid(noise(NOISE_SIDE)), cpgm.Robot(0, 0))
    started = time.perf_counter()
    whole = cpgm.render(cpgm_map, layer="probability", scale=PICTURE_SCALE, legend=False)
    render_s = time.perf_counter() - started
    assert png_size(whole) == (8192, 8192)
    deadline_ms = max(50.0, render_s * 1e3 / 4)
    env = {"CPGM_MAX_TIMEOUT_MS": str(deadline_ms)}
    with live_service(tmp_path, workers=1, **env) as server:
        maps = server.http.post("/maps", json={"map": ros_map(noise(NOISE_SIDE)), "robot": ROBOT})
        map_id, cpgm_id = maps.json()["map_id"], maps.json()["cpgm_id"]
        path = f"/maps/{map_id}/image.png?cpgm_id={cpgm_id}&layer=probability&scale=64"
        memory = Memory(server.process.pid)
        started = time.perf_counter()
        answer = server.get(path)
        elapsed = time.perf_counter() - started
        print(
            f"picture of 8192^2 px: {render_s:.2f} s in-process; with a deadline of "
            f"{deadline_ms:.0f} ms the service answered in {elapsed * 1e3:.0f} ms"
        )
        assert answer.status_code == 422
        assert error(answer)["code"] == "TIMEOUT"
        assert elapsed < render_s * 0.75  # stopped, not finished
        assert memory.peak_growth() <= 64 * MIB + RSS_NOISE  # bands, never the whole picture
        # The cancel flag: the caller goes while the picture is drawn.
        with socket.create_connection(("127.0.0.1", server.http_port), timeout=10) as sock:
            request = f"GET {path} HTTP/1.1\r\nHost: x\r\nX-Request-ID: gone-1\r\n\r\n"
            sock.sendall(request.encode())
            wait_until(lambda: admitted(server) == 1, 30, "the picture to start")
        record = log_line(server, "gone-1")
        assert record["code"] in ("CLIENT_DISCONNECTED", "TIMEOUT")
        assert float(record["duration_ms"]) < render_s * 1e3 * 0.75


# ------------------------------------------------------ 2, 3, 8: the map's YAML
def alias_bomb(keys: str | list[str] = "abcdefghi") -> bytes:
    """The 451 bytes of issue 18: eight levels of lists of nine aliases of the level below
    (under the keys ``keys``; map_server's own seven give seven levels, 4.8 M values)."""
    lines = [f"{keys[0]}: &a0 [x, x, x, x, x, x, x, x, x]"]
    for level, (_, key) in enumerate(itertools.pairwise(keys), 1):
        lines.append(f"{key}: &a{level} [{', '.join([f'*a{level - 1}'] * 9)}]")
    return ("\n".join(lines) + "\n").encode()


def test_row_2_aliases_are_refused_at_once_and_nothing_is_echoed_whole(tmp_path: Path) -> None:
    image = pgm(4, 4)
    with live_service(tmp_path) as server:
        memory = Memory(server.process.pid)
        with HealthProbe(server.url) as probe:
            for yaml in (
                alias_bomb(),
                alias_bomb(list(cpgm.mapfiles.MAP_YAML_KEYS)),
                map_yaml(origin="&m [1, 2]", mode="*m"),
                map_yaml(mode="*m"),
            ):
                started = time.perf_counter()
                answer = upload(server, {"yaml": yaml, "image": image})
                elapsed = time.perf_counter() - started
                assert answer.status_code == 422, answer.text[:300]
                detail = error(answer)
                assert detail["code"] == "VALIDATION_ERROR"
                assert any(word in detail["message"] for word in ("alias", "anchor", "the key"))
                assert len(answer.content) < 2048  # was 162 MB for mode: *alias
                assert elapsed < 1.0  # was 29 s
            time.sleep(0.3)  # probe samples after the uploads too
        assert memory.peak_growth() <= RSS_NOISE  # was +1.7 GB
        assert probe.failures == 0
        assert max(probe.latencies) < 0.5  # /healthz took 9.2 s


@pytest.mark.parametrize(
    ("fields", "where"),
    [
        ({"resolution": "1e308"}, "resolution"),
        ({"resolution": "1e-300"}, "resolution"),
        ({"origin": "[1e308, 0.0, 0.0]"}, "origin.x"),
        ({"origin": "[0.0, -2e9, 0.0]"}, "origin.y"),
        ({"origin": '"12"'}, "origin must be a list"),
        ({"origin": "12"}, "origin must be a list"),
        ({"negate": "0.5"}, "negate"),
        ({"occupied_thresh": "1.5"}, "occupied_thresh"),
    ],
)
def test_row_3_a_yaml_has_the_bounds_of_the_json_form(
    yaml_server: LiveServer, fields: dict[str, str], where: str
) -> None:
    answer = upload(yaml_server, {"yaml": map_yaml(**fields), "image": pgm(4, 4)})
    assert answer.status_code == 422, answer.text[:300]
    detail = error(answer)
    assert detail["code"] == "VALIDATION_ERROR"
    assert "yaml" in detail["message"]
    assert where in detail["message"]


def test_row_3_a_yaml_at_the_bounds_plans_inside_its_schema(yaml_server: LiveServer) -> None:
    yaml = map_yaml(resolution="1.0e4", origin="[1e9, -1e9, 0.0]")
    maps = upload(yaml_server, {"yaml": yaml, "image": pgm(4, 3)})
    assert maps.status_code == 200, maps.text[:300]
    body = {"map_id": maps.json()["map_id"], "robot": ROBOT, "ros_path": {}}
    answer = yaml_server.http.post(
        "/plan", json={**body, "start": {"cell": [0, 0]}, "goal": {"cell": [2, 3]}}
    )
    assert answer.status_code == 200, answer.text[:300]
    valid(models.PlanResponse, json.loads(answer.content))  # finite poses and lengths


@pytest.fixture(scope="module")
def yaml_server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[LiveServer]:
    with live_service(tmp_path_factory.mktemp("yaml")) as server:
        yield server


def test_row_8_a_large_yaml_is_refused_by_its_size_and_an_unknown_key_by_its_name(
    yaml_server: LiveServer,
) -> None:
    scalars = ", ".join(["1"] * 500_000)
    huge = map_yaml(extra=f"[{scalars}]")  # 976 KiB, as in issue 18
    assert len(huge) > 900_000
    memory = Memory(yaml_server.process.pid)
    started = time.perf_counter()
    answer = upload(yaml_server, {"yaml": huge, "image": pgm(4, 4)})
    elapsed = time.perf_counter() - started
    assert answer.status_code == 413, answer.text[:300]
    assert error(answer)["details"]["max_bytes"] == 65_536
    assert elapsed < 2.0  # was 14.8 s, and accepted
    under = map_yaml(extra=f"[{', '.join(['1'] * 20_000)}]")  # 60 KiB: under the limit
    started = time.perf_counter()
    answer = upload(yaml_server, {"yaml": under, "image": pgm(4, 4)})
    assert answer.status_code == 422, answer.text[:300]
    assert "the key 'extra', which map_server does not read" in error(answer)["message"]
    assert time.perf_counter() - started < 1.0
    assert memory.peak_growth() <= RSS_NOISE  # was +249 MiB


# ---------------------------------------------------------------- 4: the image
def png_declaring(width: int, height: int) -> bytes:
    """A 69-byte PNG whose header declares ``width`` x ``height`` pixels (issue 18)."""
    picture = Image.new("L", (1, 1), 0)
    buffer = io.BytesIO()
    picture.save(buffer, format="PNG")
    data = bytearray(buffer.getvalue())
    data[16:24] = width.to_bytes(4, "big") + height.to_bytes(4, "big")
    return bytes(data)


def saved(fmt: str) -> bytes:
    buffer = io.BytesIO()
    Image.new("RGB" if fmt == "EPS" else "L", (4, 4), 254).save(buffer, format=fmt)
    return buffer.getvalue()


IMAGE_CASES = [
    ("png 179 M px", png_declaring(13_400, 13_400), 413, "PAYLOAD_TOO_LARGE"),
    ("pgm 179 M px", b"P5\n13400 13400\n255\n", 413, "PAYLOAD_TOO_LARGE"),
    ("truncated pgm", pgm(8, 8)[:-5], 422, "could not be decoded"),
    ("pgm maxval 0", b"P5\n2 2\n0\n" + bytes(4), 422, "maxval"),
    ("pgm maxval 70000", b"P5\n2 2\n70000\n" + bytes(8), 422, "maxval"),
    ("p2 above maxval", b"P2\n2 2\n10\n1 2 3 400\n", 422, "could not be decoded"),
    ("png without data", png_declaring(4, 4)[:33], 422, "could not be decoded"),
    *[
        (fmt, saved(fmt), 422, "not an image in a format map_saver writes")
        for fmt in ("EPS", "TIFF", "GIF", "JPEG", "WEBP", "ICO")
    ],
]


def test_row_4_every_image_is_a_4xx_that_names_the_part_and_bmp_is_read(tmp_path: Path) -> None:
    yaml = map_yaml()
    with live_service(tmp_path) as server:
        memory = Memory(server.process.pid)
        for name, image, status, expected in IMAGE_CASES:
            for files in ({"yaml": yaml, "image": image}, {"image": image}):
                request = None if "yaml" in files else {"map": {"resolution": 0.05}, "robot": ROBOT}
                started = time.perf_counter()
                answer = upload(server, files, request)
                assert answer.status_code == status, (name, answer.text[:300])
                detail = error(answer)
                assert expected in detail["message"] or detail["code"] == expected, name
                if status == 422:
                    assert detail["message"].startswith("the image part"), name
                else:
                    assert detail["details"]["max_cells"] == 16_777_216
                assert time.perf_counter() - started < 2.0, name
        bmp = upload(server, {"yaml": yaml, "image": saved("BMP")})
        assert bmp.status_code == 200, bmp.text[:300]
        assert (bmp.json()["width"], bmp.json()["height"]) == (4, 4)
        assert memory.peak_growth() <= RSS_NOISE
        assert "Ghostscript" not in server.log_text()
        assert "INTERNAL_ERROR" not in server.log_text()


# ------------------------------------------------------ 5, 6: zenoh, untrusted
ATTACHMENTS = [
    ("5000 brackets", b"[" * 5000),
    ("timeout_ms of 401 digits", b'{"timeout_ms": 1' + b"0" * 400 + b"}"),
    ("timeout_ms of 20 000 digits", b'{"timeout_ms": 1' + b"0" * 20_000 + b"}"),
    ("a lone surrogate key", b'{"api_key": "\\ud800"}'),
    ("a lone surrogate id", b'{"api_key": "key", "request_id": "\\udfff"}'),
    ("not UTF-8", b'{"api_key": "\xff\xfe"}'),
    ("NaN", b'{"api_key": "key", "timeout_ms": NaN}'),
    ("a list", b"[1, 2, 3]"),
    ("an unknown field", b'{"api_key": "key", "deadline": 5}'),
    ("a number as the key", b'{"api_key": 12345}'),
]


def zenoh_count(server: LiveServer, route: str, code: str) -> float:
    metrics = server.get("/metrics").text
    return metric_value(metrics, "cpgm_requests_total", transport="zenoh", route=route, code=code)


def test_row_5_every_malformed_attachment_gets_a_counted_422(tmp_path: Path) -> None:
    with live_service(tmp_path, CPGM_ZENOH_ENABLED="true", CPGM_API_KEY="key") as server:
        plan = json.dumps(small_plan()).encode()
        with zenoh.open(zenoh_config(connect=[server.endpoint])) as session:
            wait_for_queryable(session, "cpgm/plan")
            for name, attachment in ATTACHMENTS:
                started = time.perf_counter()
                replies = list(
                    session.get("cpgm/plan", payload=plan, attachment=attachment, timeout=30)
                )
                assert len(replies) == 1, name  # was: no reply at all
                assert replies[0].err is not None, name
                body = json.loads(replies[0].err.payload.to_bytes())
                assert (body["status"], body["error"]["code"]) == (422, "VALIDATION_ERROR"), name
                assert len(replies[0].err.payload.to_bytes()) < 1024, name
                assert time.perf_counter() - started < 2.0, name
            answer = list(session.get("cpgm/plan", payload=plan, attachment=b'{"api_key": "key"}'))
            assert answer[0].ok is not None  # and the service answers the next one
        counted = zenoh_count(server, "plan", "VALIDATION_ERROR")
        assert counted == len(ATTACHMENTS)  # was: nothing counted
        log = server.log_text()
        assert "callback error" not in log
        assert "Traceback" not in log
        assert "INTERNAL_ERROR" not in log  # the surrogate key was a 500


def test_row_6_a_zenoh_image_payload_is_refused_by_its_size_before_it_is_read(
    tmp_path: Path,
) -> None:
    with live_service(tmp_path, CPGM_ZENOH_ENABLED="true") as server:
        map_id = cached_map(server, [[0, 1], [0, 0]])
        payload = b'{"layer": [' + b"0, " * (17 * MIB) + b"0]}"  # 50 MiB
        memory = Memory(server.process.pid)
        with HealthProbe(server.url) as probe:
            with zenoh.open(zenoh_config(connect=[server.endpoint])) as session:
                key = f"cpgm/maps/{map_id}/image"
                wait_for_queryable(session, key)
                started = time.perf_counter()
                replies = list(session.get(key, payload=payload, timeout=60))
                elapsed = time.perf_counter() - started
                small = list(session.get(key, payload=b'{"scale": 2}', timeout=30))
            time.sleep(0.3)
        growth = memory.peak_growth()
        print(
            f"zenoh image payload of {len(payload) / MIB:.0f} MiB: {elapsed:.2f} s, peak "
            f"+{growth / MIB:.0f} MiB, /healthz max {max(probe.latencies) * 1e3:.0f} ms"
        )
        assert len(replies) == 1
        assert replies[0].err is not None
        body = json.loads(replies[0].err.payload.to_bytes())
        assert (body["status"], body["error"]["code"]) == (413, "PAYLOAD_TOO_LARGE")  # was 422
        assert body["error"]["details"]["max_bytes"] == 16_384
        # zenoh's own receive buffers hold the payload once; nothing parses it (was +1.7 GB).
        assert growth <= 2 * len(payload) + RSS_NOISE
        assert probe.failures == 0
        assert max(probe.latencies) < 0.5  # /healthz stalled 3.6 s
        assert small[0].ok is not None


def test_row_10_a_zenoh_image_payload_is_strict_json(tmp_path: Path) -> None:
    with live_service(tmp_path, CPGM_ZENOH_ENABLED="true") as server:
        map_id = cached_map(server, [[0, 1], [0, 0]])
        with zenoh.open(zenoh_config(connect=[server.endpoint])) as session:
            key = f"cpgm/maps/{map_id}/image"
            wait_for_queryable(session, key)
            for options in ({"scale": True}, {"scale": "0.5"}, {"legend": "yes"}, {"x": 1}):
                replies = list(session.get(key, payload=json.dumps(options).encode()))
                assert replies[0].err is not None, options  # was coerced
                body = json.loads(replies[0].err.payload.to_bytes())
                assert (body["status"], body["error"]["code"]) == (422, "VALIDATION_ERROR")
            payload = json.dumps({"scale": 2, "legend": False, "layer": "occupancy"}).encode()
            replies = list(session.get(key, payload=payload))
            assert replies[0].ok is not None
            assert png_size(replies[0].ok.payload.to_bytes()) == (4, 4)
        # Over HTTP the same options are query text, read as before.
        answer = server.get(f"/maps/{map_id}/image.png?scale=2&legend=false")
        assert answer.status_code == 200


# ----------------------------------------------------------- 7: a MovingAI part
def test_row_7_a_movingai_part_over_the_cell_limit_is_refused_from_its_header(
    tmp_path: Path,
) -> None:
    side = 8000
    document = f"type octile\nheight {side}\nwidth {side}\nmap\n".encode()
    document += (b"." * side + b"\n") * side  # 61 MiB
    with live_service(tmp_path) as server:
        memory = Memory(server.process.pid)
        with HealthProbe(server.url) as probe:
            started = time.perf_counter()
            answer = upload(
                server, {"movingai": document}, {"map": {"resolution": 1.0}, "robot": ROBOT}
            )
            elapsed = time.perf_counter() - started
            time.sleep(0.3)
        print(
            f"movingai {len(document) / MIB:.0f} MiB: 413 in {elapsed:.2f} s, peak "
            f"+{memory.peak_growth() / MIB:.0f} MiB, /healthz max "
            f"{max(probe.latencies) * 1e3:.0f} ms"
        )
        assert answer.status_code == 413, answer.text[:300]
        assert error(answer)["details"] == {"cells": side * side, "max_cells": 16_777_216}
        assert elapsed < 3.0  # was 4.8 s
        # The body and its part, no parse: at most 3x the body (was +593 MiB).
        assert memory.peak_growth() <= 3 * len(document) + RSS_NOISE
        assert probe.failures == 0
        assert probe.p99() <= HEALTHZ_P99_S  # was up to 1.49 s


# ------------------------------------------------------------ 9: picture sizes
def test_row_9_pictures_are_bounded_before_they_are_drawn_and_drawn_in_bands(
    tmp_path: Path,
) -> None:
    with live_service(tmp_path) as server:
        wide = cached_map(server, np.zeros((1, 16384), np.int8))
        answer = server.get(f"/maps/{wide}/image.png?scale=64")
        assert answer.status_code == 422, answer.text[:300]  # was 1 048 576 x 64 px
        assert error(answer)["details"]["max_scale"] == 0.5
        fits = server.get(f"/maps/{wide}/image.png?scale=0.5")
        assert fits.status_code == 200
        assert png_size(fits.content) == (8192, 1)
        # Two plans with the largest pictures at once: each drawn a band at a time.
        side = 1024
        map_id = cached_map(server, noise(side))
        body = {
            "map_id": map_id,
            "robot": ROBOT,
            "start": {"cell": [0, 0]},
            "goal": {"cell": [0, 0]},
            "render": {"layer": "probability", "max_size_px": 8192},
        }
        server.http.post("/plan", json=body)  # the CPGM built first, outside the measure
        memory = Memory(server.process.pid)
        answers: list[httpx.Response] = []

        def ask() -> None:
            answers.append(httpx.post(f"{server.url}/plan", json=body, timeout=300))

        askers = [threading.Thread(target=ask) for _ in range(2)]
        for asker in askers:
            asker.start()
        for asker in askers:
            asker.join(300)
        growth = memory.peak_growth()
        sizes = [len(answer.content) for answer in answers]
        print(
            f"two 8192^2 renders: answers {[s >> 20 for s in sizes]} MiB, peak +{growth >> 20} MiB"
        )
        for answer in answers:
            assert answer.status_code == 200, answer.text[:300]
            render = answer.json()["render"]
            assert render["scale"] == 8.0
            png = base64.b64decode(render["png"])
            assert png_size(png) == (render["width"], render["height"])
            assert render["height"] == 8192 + 16  # the map area, and the legend's margins
        # Each: its answer (the PNG, base64 and JSON copies of it) and a few bands (was
        # +750 MiB, 2.2 GiB for the process).
        assert growth <= sum(3 * size for size in sizes) + 2 * 32 * MIB + RSS_NOISE


# --------------------------------------------------------- 10: contract details
def test_row_10_a_batch_answers_its_picture(tmp_path: Path) -> None:
    with live_service(tmp_path) as server:
        body = {
            **{k: v for k, v in small_plan().items() if k not in ("start", "goal")},
            "tasks": [{"start": {"cell": [0, 0]}, "goal": {"cell": [7, 7]}}],
            "render": {"layer": "zone", "legend": False, "max_size_px": 64},
        }
        answer = server.http.post("/plan/batch", json=body)
        assert answer.status_code == 200, answer.text[:300]
        render = answer.json()["render"]  # was accepted and never answered
        assert (render["width"], render["height"], render["scale"]) == (64, 64, 8.0)
        assert png_size(base64.b64decode(render["png"])) == (64, 64)
        valid(models.BatchResponse, json.loads(answer.content))


def test_row_10_encodings_are_what_was_asked_for_and_nothing_after_a_gzip_stream(
    tmp_path: Path,
) -> None:
    plan = json.dumps(small_plan()).encode()
    with live_service(tmp_path) as server:
        for accept, compressed in (
            ("gzip", True),
            ("gzip;q=0", False),  # was gzip
            ("GZIP; q=0.000", False),
            ("*;q=0", False),
            ("identity, *;q=0.5", True),
            ("br", False),
            ("x-gzip;q=1", True),
        ):
            answer = server.http.post("/plan", content=plan, headers={"Accept-Encoding": accept})
            assert answer.status_code == 200
            assert (answer.headers.get("content-encoding") == "gzip") is compressed, accept
        for body in (gzip.compress(plan) + b"\n", gzip.compress(plan) * 2):  # were ignored
            answer = server.http.post("/plan", content=body, headers={"Content-Encoding": "gzip"})
            assert answer.status_code == 422, answer.text[:300]
            assert "one gzip stream" in error(answer)["message"]
        assert server.http.post(
            "/plan", content=gzip.compress(plan), headers={"Content-Encoding": "gzip"}
        ).status_code == 200  # fmt: skip


def test_row_10_a_gzip_image_payload_over_zenoh_is_read(tmp_path: Path) -> None:
    with live_service(tmp_path, CPGM_ZENOH_ENABLED="true") as server:
        map_id = cached_map(server, [[0, 1], [0, 0]])
        with zenoh.open(zenoh_config(connect=[server.endpoint])) as session:
            key = f"cpgm/maps/{map_id}/image"
            wait_for_queryable(session, key)
            payload = gzip.compress(json.dumps({"scale": 3}).encode())
            replies = list(session.get(key, payload=payload, timeout=30))
        assert len(replies) == 1
        assert replies[0].ok is not None, replies[0].err  # was a 422
        assert png_size(replies[0].ok.payload.to_bytes()) == (6, 6)


def test_row_10_disconnects_log_nothing_but_their_line(tmp_path: Path) -> None:
    with live_service(tmp_path, workers=1) as server:
        map_id = str(
            server.http.post("/maps", json={"map": open_map(2000), "robot": ROBOT}).json()["map_id"]
        )
        body = json.dumps({"map_id": map_id, "robot": ROBOT, **long_plan(2000)}).encode()
        for attempt in range(5):
            with socket.create_connection(("127.0.0.1", server.http_port), timeout=10) as sock:
                sock.sendall(
                    (
                        f"POST /plan HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n"
                        f"X-Request-ID: gone-{attempt}\r\nContent-Length: {len(body)}\r\n\r\n"
                    ).encode()
                    + body
                )
                wait_until(lambda: admitted(server) == 1, 30, "the plan to start")
            assert log_line(server, f"gone-{attempt}")["code"] == "CLIENT_DISCONNECTED"
        time.sleep(0.5)
        log = server.log_text()
        assert "Task exception was never retrieved" not in log  # was there for every one
        assert "Traceback" not in log


def test_row_10_no_redirect_follows_the_host_header(tmp_path: Path) -> None:
    with live_service(tmp_path) as server:
        for path in ("/viewer/", "/", "/plan/", "/maps/", "/docs/"):
            answer = server.http.get(path, headers={"Host": "evil.example"}, follow_redirects=False)
            location = answer.headers.get("location", "")
            assert "evil" not in location, (path, location)  # was http://evil.example/viewer
        assert server.get("/viewer/").headers["location"] == "../viewer"
        assert server.http.get("/viewer/", follow_redirects=True).url.path == "/viewer"


# ----------------------------------------------------------- a stuck worker
def test_a_stuck_worker_makes_the_service_not_ready_and_sigterm_still_ends_it(
    tmp_path: Path,
) -> None:
    grace_s = 3.0
    env = {
        "CPGM_ZENOH_ENABLED": "false",
        "CPGM_MAX_TIMEOUT_MS": "500",
        "CPGM_STUCK_WORKER_S": "1.5",
        "CPGM_SHUTDOWN_GRACE_S": str(grace_s),
    }
    argv = [sys.executable, "-m", "tests.reliability.stalled_serve"]
    server = LiveServer(tmp_path, env=env, workers=2, argv=argv)
    try:
        server.wait_ready()
        map_id = cached_map(server, np.zeros(STALL_SHAPE, np.int8))

        def ask_for_the_picture() -> None:
            with contextlib.suppress(httpx.HTTPError):  # it never answers: the process ends
                httpx.get(f"{server.url}/maps/{map_id}/image.png", timeout=60)

        stuck = threading.Thread(target=ask_for_the_picture, daemon=True)
        stuck.start()
        wait_until(lambda: server.get("/readyz").status_code == 503, 30, "/readyz 503")
        readiness = server.get("/readyz").json()
        assert readiness["status"] == "stuck"
        assert readiness["stuck_worker"] is True
        # Alive, and the other worker still plans.
        assert server.get("/healthz").status_code == 200
        assert server.http.post("/plan", json=small_plan()).status_code == 200
        metrics = server.get("/metrics").text
        assert metric_value(
            metrics, "cpgm_requests_total", transport="http", route="readyz", code="STUCK"
        ) >= 1  # fmt: skip
        stopped = time.monotonic()
        code = server.stop(timeout_s=grace_s + 10, sig=signal.SIGTERM)
        took = time.monotonic() - stopped
    finally:
        if server.process.poll() is None:
            server.process.kill()
    print(f"SIGTERM with a stuck worker: exited {code} after {took:.2f} s (grace {grace_s} s)")
    assert code == EXIT_WORKER_BUSY  # was: alive for good
    assert took <= grace_s + 1.0  # the grace, and the exit itself
    assert "shutdown grace over with a worker still busy" in server.log_text()
