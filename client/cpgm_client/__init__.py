"""Client of the CPGM planning service, over HTTP or Eclipse Zenoh.

:class:`Client` (blocking) and :class:`AsyncClient` (asyncio) have the same
methods: :meth:`~Client.plan`, :meth:`~Client.plan_batch`,
:meth:`~Client.upload_map`, :meth:`~Client.map_info`, :meth:`~Client.list_maps`,
:meth:`~Client.update_map` (patch a named map) and :meth:`~Client.validate_path`.
They answer typed results with numpy arrays, send a map once and by ``map_id`` afterwards (again
inline if the service lost it), wait out ``OVERLOADED`` as the service asks,
retry transport failures, fail over between HTTP base URLs, and give each call
a deadline. Failures raise the exception of the service's error code; the tree
is in :mod:`cpgm_client._errors`.

Importing it loads neither the service nor its server stack (FastAPI, uvicorn,
numba, pydantic); zenoh is imported only when a zenoh session is asked for.

.. code-block:: python

    import numpy as np
    from cpgm_client import Cell, Client, NoPath, OccupancyGrid

    grid = OccupancyGrid(np.zeros((40, 60), np.int8), resolution_m=0.05)
    with Client.http("http://127.0.0.1:8000", timeout_s=5) as client:
        handle = client.upload_map(grid, robot=0.2)       # the CPGM is built once
        try:
            result = client.plan(handle, Cell(0, 0), Cell(39, 59))
        except NoPath as exc:
            print(exc.message)
        else:
            print(result.path.poses, result.metrics.length_m)
"""

from __future__ import annotations

from cpgm_client._client import AsyncClient, Client
from cpgm_client._core import ClientOptions, MapRef
from cpgm_client._errors import (
    BadRequest,
    CpgmClientError,
    DeadlineExceeded,
    ExpansionLimit,
    GoalBlocked,
    GoalOutOfBounds,
    InternalError,
    MapNotFound,
    NoPath,
    Overloaded,
    PayloadTooLarge,
    PlanningError,
    ProtocolError,
    SearchLimit,
    SearchTimeout,
    ServiceError,
    StartBlocked,
    StartOutOfBounds,
    StoreUnavailable,
    TransportError,
    Unauthorized,
    Unreachable,
    UnsupportedMediaType,
    ValidationError,
    VersionConflict,
)
from cpgm_client._protocol import Retry
from cpgm_client._results import (
    BatchResult,
    Cache,
    CellBox,
    CpgmSummary,
    LegMetrics,
    MapHandle,
    MapInfo,
    MapList,
    MapListing,
    MapUpdate,
    Metrics,
    Path,
    PathValidity,
    PlanResult,
    Reached,
    SmoothedMetrics,
    TaskPlan,
)
from cpgm_client._transports import (
    AsyncHttpTransport,
    AsyncTransport,
    AsyncZenohTransport,
    HttpTransport,
    SyncTransport,
    ZenohTransport,
)
from cpgm_client._wire import (
    Cell,
    LayerName,
    MapLike,
    OccupancyGrid,
    Point,
    PointLike,
    RobotLike,
    Task,
    TaskLike,
)
from cpgm_client._zenoh import zenoh_config

__version__ = "0.1.0"

__all__ = [
    "AsyncClient",
    "AsyncHttpTransport",
    "AsyncTransport",
    "AsyncZenohTransport",
    "BadRequest",
    "BatchResult",
    "Cache",
    "Cell",
    "CellBox",
    "Client",
    "ClientOptions",
    "CpgmClientError",
    "CpgmSummary",
    "DeadlineExceeded",
    "ExpansionLimit",
    "GoalBlocked",
    "GoalOutOfBounds",
    "HttpTransport",
    "InternalError",
    "LayerName",
    "LegMetrics",
    "MapHandle",
    "MapInfo",
    "MapLike",
    "MapList",
    "MapListing",
    "MapNotFound",
    "MapRef",
    "MapUpdate",
    "Metrics",
    "NoPath",
    "OccupancyGrid",
    "Overloaded",
    "Path",
    "PathValidity",
    "PayloadTooLarge",
    "PlanResult",
    "PlanningError",
    "Point",
    "PointLike",
    "ProtocolError",
    "Reached",
    "Retry",
    "RobotLike",
    "SearchLimit",
    "SearchTimeout",
    "ServiceError",
    "SmoothedMetrics",
    "StartBlocked",
    "StartOutOfBounds",
    "StoreUnavailable",
    "SyncTransport",
    "Task",
    "TaskLike",
    "TaskPlan",
    "TransportError",
    "Unauthorized",
    "Unreachable",
    "UnsupportedMediaType",
    "ValidationError",
    "VersionConflict",
    "ZenohTransport",
    "__version__",
    "zenoh_config",
]
