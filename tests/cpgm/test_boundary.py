"""The package boundary: what ``import cpgm`` loads, what it exports, and ``warmup``."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap

import numpy as np

import cpgm

FORBIDDEN = ("fastapi", "pydantic", "pydantic_core", "starlette", "zenoh", "uvicorn")
# PyYAML and SciPy are not listed: numba itself imports them (its config file, LAPACK).
LAZY = ("PIL",)


def run_fresh(code: str) -> str:
    """Run ``code`` in a fresh interpreter and return what it printed."""
    completed = subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code)],
        capture_output=True,
        text=True,
        check=False,
        timeout=240,
    )
    assert completed.returncode == 0, completed.stderr
    return completed.stdout


def test_import_cpgm_loads_no_web_or_messaging_framework() -> None:
    out = run_fresh(
        """
        import json, sys
        import cpgm
        print(json.dumps(sorted(sys.modules)))
        """
    )
    loaded = set(json.loads(out))
    assert "cpgm" in loaded
    assert "numba" in loaded  # the check sees real imports
    for name in FORBIDDEN + LAZY:
        offenders = sorted(m for m in loaded if m == name or m.startswith(name + "."))
        assert not offenders, f"import cpgm loaded {offenders}"


def test_warmup_compiles_every_specialisation_that_planning_uses() -> None:
    # After warmup, building and planning (both modes, every heuristic, both
    # connectivities, the turns tie-break on and off, the wide-window distance pass)
    # must not add a single
    # compiled specialisation: otherwise the first request pays compilation
    # despite a server reporting ready.
    out = run_fresh(
        """
        import importlib, json, pkgutil
        import numpy as np
        from numba.core.registry import CPUDispatcher
        import cpgm
        import cpgm._kernels

        from cpgm._kernels import search

        def compiled():
            kernels = {}
            for module in pkgutil.iter_modules(cpgm._kernels.__path__, "cpgm._kernels."):
                for name, value in vars(importlib.import_module(module.name)).items():
                    if isinstance(value, CPUDispatcher):
                        kernels[f"{module.name}.{name}"] = value
            # The search kernels, one per feature set (compiled on first use).
            for key, value in search._KERNELS.items():
                kernels[f"cpgm._kernels.search.astar{list(key)}"] = value
            return {name: len(f.signatures) for name, f in kernels.items()}

        cpgm.warmup()
        before = compiled()
        grid = np.zeros((40, 60), np.int8)
        grid[10:30, 20] = 1
        grid[5, 40] = -1
        for unknown in ("obstacle", "free"):
            occupancy = cpgm.OccupancyMap.from_grid(grid, resolution=0.1, unknown=unknown)
            for mode in ("exponential", "zoned"):
                for radius in (0.0, 0.2, 3.0):
                    c = cpgm.build_cpgm(occupancy, cpgm.Robot.circle(radius),
                                        cpgm.CpgmParams(mode=mode))
                    # Live maps: every patch kind, an update in place, obstacles, validation.
                    live = cpgm.LiveMap(occupancy)
                    with live.acquire() as version:
                        live.cpgm(version, c.robot, c.params)
                    for value in (100, 0, -1):
                        live.update([
                            cpgm.CellPatch(3, 3, 4, 2, [value] * 8),
                            cpgm.PolygonPatch([(0.5, 0.5), (2.0, 0.7), (1.0, 3.0)], "occupied"),
                            cpgm.CirclePatch(4.0, 2.0, 0.6, "free"),
                        ])
                    cpgm.validate_path(cpgm.with_obstacles(c, [cpgm.CirclePatch(1.0, 1.0, 0.3)]),
                                       poses=[(0.05, 0.05), (9.0, 9.0)], max_probability=0.5)
                    for heuristic in cpgm.Heuristic:
                        for diagonal, cutting in ((True, False), (False, False), (True, True)):
                            params = cpgm.PlannerParams(
                                heuristic=heuristic, diagonal=diagonal, corner_cutting=cutting,
                                landmarks=2, goal_tolerance_m=0.3, allow_start_in_fatal=True,
                                allow_partial=True, max_expansions=500)
                            tables = None
                            if heuristic is cpgm.Heuristic.LANDMARKS:
                                tables = cpgm.build_landmarks(c, params)
                            for goal in ((39, 59), (20, 20)):
                                try:
                                    cpgm.plan(c, (0, 0), goal, params, via=[(5, 5)],
                                              goal_yaw=1.0, landmarks=tables)
                                except cpgm.PlanningError:
                                    pass
        c = cpgm.build_cpgm(occupancy, cpgm.Robot.circle(0.0))
        for heuristic in cpgm.Heuristic:  # the turns tie-break off: kernels of their own
            params = cpgm.PlannerParams(heuristic=heuristic, landmarks=2, prefer_straight=False)
            tables = None
            if heuristic is cpgm.Heuristic.LANDMARKS:
                tables = cpgm.build_landmarks(c, params)
            cpgm.plan(c, (0, 0), (39, 59), params, landmarks=tables)
        after = compiled()
        print(json.dumps([before, after]))
        """
    )
    before, after = json.loads(out)
    assert after == before
    # Helpers inlined into a kernel have no specialisation of their own; every
    # kernel called from Python has exactly one.
    assert set(before.values()) == {0, 1}, before
    for name in (
        "layers._build_layers",
        "search._trace_cost",
        "path._assemble",
        "layers._passable_minima",
        "raster._polygon_mask",
        "raster._polygon_crossing",
    ):
        assert before[f"cpgm._kernels.{name}"] == 1, name
    # One search kernel per heuristic, with and without the turns tie-break.
    astar = [name for name in before if ".astar[" in name]
    assert len(astar) >= 2 * len(cpgm.Heuristic), astar


def test_warmup_runs_and_can_be_repeated() -> None:
    cpgm.warmup()
    cpgm.warmup()
    c = cpgm.build_cpgm(cpgm.OccupancyMap.from_grid(np.zeros((2, 2), np.int8)), cpgm.Robot(0, 0))
    assert cpgm.plan(c, (0, 0), (1, 1)).cells.tolist() == [[0, 0], [1, 1]]


def test_public_names_are_exported() -> None:
    assert sorted(cpgm.__all__) == sorted(set(cpgm.__all__))
    for name in cpgm.__all__:
        assert hasattr(cpgm, name), name
    for name in (
        "OccupancyMap",
        "Robot",
        "CpgmParams",
        "build_cpgm",
        "plan",
        "plan_world",
        "PlannerParams",
        "SearchWorkspace",
        "read_movingai",
        "read_ros_map",
        "warmup",
        "StartBlocked",
        "InvalidInput",
    ):
        assert name in cpgm.__all__
