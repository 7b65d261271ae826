"""A fleet manager over HTTP with the client library: one map, one batch of plans for its robots.

    python examples/fleet_client.py [--url http://127.0.0.1:8000 ...] [--api-key KEY]

Uploads the map once (the service builds its CPGM for the fleet's robot size,
and a goal field for each station the fleet drives to), then plans every robot's
task in one batch by ``map_id``: a leg to a station follows its field instead of
searching. Several ``--url`` are tried in turn when one is down. Needs
``pip install ./client``.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np
from cpgm_client import Cell, Client, CpgmClientError, OccupancyGrid, Point, ServiceError, Task

GRID = np.array(
    [
        [0, 0, 0, 0, 0, 0, 0, 0],
        [0, 0, 0, 0, 0, 0, 0, 0],
        [0, 0, 1, 1, 1, 1, 0, 0],
        [0, 0, 0, 0, 0, 1, 0, 0],
        [0, 0, 0, 0, 0, 1, 0, 0],
        [0, 0, 0, 0, 0, 0, 0, 0],
    ],
    dtype=np.int8,
)
ROBOT_RADIUS_M = 0.1
STATIONS: list[Point | Cell] = [Point(0.35, 0.45), Cell(0, 7)]
TASKS = {
    "amr-1": Task(Cell(0, 0), STATIONS[0]),
    "amr-2": Task(Cell(5, 0), STATIONS[1], via=[Cell(5, 7)]),
    "amr-3": Task(Cell(0, 0), Cell(2, 3)),  # an obstacle: this one fails alone
}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--url", action="append", help="base URL (repeat for failover)")
    parser.add_argument("--api-key")
    args = parser.parse_args(argv)

    try:
        with Client.http(args.url or ["http://127.0.0.1:8000"], api_key=args.api_key) as client:
            handle = client.upload_map(
                OccupancyGrid(GRID, resolution_m=0.1),
                robot=ROBOT_RADIUS_M,
                layers=["zone"],
                goal_fields=STATIONS,
            )
            print("map_id:", handle.map_id)
            print("zones:", handle.zone_counts)
            print("stations:", [field["cell"] for field in handle.goal_fields])
            batch = client.plan_batch(handle, TASKS.values())
    except CpgmClientError as exc:
        print(f"{type(exc).__name__}: {exc}", file=sys.stderr)
        return 1
    for robot, result in zip(TASKS, batch.results, strict=True):
        if isinstance(result, ServiceError):
            print(f"{robot} failed: {result.code}")
        else:
            print(f"{robot} path: {result.path.cells.tolist()}")
            along = [leg.goal_field for leg in result.metrics.legs]
            print(f"{robot} legs along a goal field: {along}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
