"""The README's tables match the code, and its curl example plans the path it says.

tests/test_doc_examples.py runs every example of the README against a real server.
"""

from __future__ import annotations

import re
import time
from pathlib import Path

from fastapi.testclient import TestClient

from service.api import create_app
from service.errors import ERROR_TABLE
from service.settings import Settings, ZenohSettings, environment_names

README = (Path(__file__).resolve().parents[1] / "README.md").read_text()


def test_curl_example_plans_a_path() -> None:
    body = re.search(r"curl -s http://127\.0\.0\.1:8000/plan .*? -d '(\{.*?\})'", README, re.S)
    assert body is not None, "the README's curl example is gone"
    settings = Settings(zenoh=ZenohSettings(enabled=False))
    with TestClient(create_app(settings)) as client:
        deadline = time.monotonic() + 60
        while client.get("/readyz").status_code != 200:
            assert time.monotonic() < deadline
            time.sleep(0.05)
        answer = client.post("/plan", content=body.group(1))
    assert answer.status_code == 200, answer.text
    plan = answer.json()
    assert plan["path"]["cells"][0] == [0, 0]
    assert plan["path"]["cells"][-1] == [2, 3]  # x = 0.175 m, y = 0.125 m at 0.05 m per cell
    assert set(plan["layers"]) == {"zone"}


def test_settings_table_lists_every_setting() -> None:
    documented = set(re.findall(r"^\| `(CPGM_[A-Z0-9_]+)` \|", README, re.M))
    assert documented == {name for name, _ in environment_names()}


def test_error_table_lists_every_code() -> None:
    section = README.split("## Errors", 1)[1].split("\n## ", 1)[0]
    documented: dict[str, int] = {}
    for row in re.findall(r"^\| (`[A-Z_]+`(?: / `[A-Z_]+`)?) \| (\d{3}) \|", section, re.M):
        for code in re.findall(r"`([A-Z_]+)`", row[0]):
            documented[code] = int(row[1])
    assert documented == dict(ERROR_TABLE.values())
