"""Plan a path over HTTP: send a small map once, then plan again by its map_id.

    python examples/http_client.py [--url http://127.0.0.1:8000] [--api-key KEY]

Needs only the Python standard library.
"""

from __future__ import annotations

import argparse
import json
import sys
import urllib.error
import urllib.request
from typing import Any

GRID = [
    [0, 0, 0, 0, 0, 0, 0, 0],
    [0, 0, 0, 0, 0, 0, 0, 0],
    [0, 0, 1, 1, 1, 1, 0, 0],
    [0, 0, 0, 0, 0, 1, 0, 0],
    [0, 0, 0, 0, 0, 1, 0, 0],
    [0, 0, 0, 0, 0, 0, 0, 0],
]


def post(url: str, body: dict[str, Any], api_key: str | None = None) -> tuple[int, dict[str, Any]]:
    """POST ``body`` as JSON; return the status and the decoded JSON answer."""
    headers = {"Content-Type": "application/json"}
    if api_key:
        headers["X-API-Key"] = api_key
    request = urllib.request.Request(url, json.dumps(body).encode(), headers, method="POST")
    try:
        with urllib.request.urlopen(request, timeout=30) as response:
            return response.status, json.loads(response.read())
    except urllib.error.HTTPError as error:
        return error.code, json.loads(error.read())


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--url", default="http://127.0.0.1:8000")
    parser.add_argument("--api-key")
    args = parser.parse_args(argv)

    request: dict[str, Any] = {
        "map": {"grid": GRID, "resolution": 0.1},
        "robot": {"radius": 0.1},
        "start": {"cell": [0, 0]},
        "goal": {"x": 0.35, "y": 0.45},
    }
    status, first = post(f"{args.url}/plan", request, args.api_key)
    if status != 200:
        print(json.dumps(first), file=sys.stderr)
        return 1
    print("path:", first["path"]["cells"])
    print("metrics:", json.dumps(first["metrics"]))

    # The service keeps the map: refer to it by id from now on.
    del request["map"]
    request["map_id"] = first["map_id"]
    status, second = post(f"{args.url}/plan", request, args.api_key)
    if status != 200:
        print(json.dumps(second), file=sys.stderr)
        return 1
    print("by map_id, cache:", second["cache"])
    return 0


if __name__ == "__main__":
    sys.exit(main())
