"""Every operation the service answers, declared once; each transport is generated from it.

An :class:`Operation` names one thing the handler does and where each transport
serves it: its HTTP method and path, its zenoh key (under ``<prefix>``), the
model its body (or query parameters) is validated against, and the type of its
answer. From :data:`OPERATIONS`:

- :mod:`service.api.routes` adds one FastAPI route each (endpoint, OpenAPI entry);
- :mod:`service.zenoh_transport` declares one queryable each;
- :mod:`service.api.limits` knows which paths take a body;
- the handler (:class:`~service.handler.PlanningService`) answers each with the
  method registered for it (``@answers(PLAN)``), and checks that every
  operation has one;
- ``tests/service/test_api_doc.py`` expects docs/api.md to list every path and key,
  and ``tests/client/test_operations.py`` checks the client's own tables against it.

``{name}`` in a path or key is a path parameter: on HTTP a path segment, on zenoh
one chunk of the key (declared as ``*``). The handler validates its value (after
the API key), so a malformed one is the usual ``VALIDATION_ERROR``.

=====================  =====================================  ==========================
operation              HTTP                                   zenoh (``<prefix>/...``)
=====================  =====================================  ==========================
``plan``               ``POST /plan``                         ``plan``
``plan_batch``         ``POST /plan/batch``                   ``plan/batch``
``maps``               ``POST /maps``                         ``maps``
``maps_list``          ``GET /maps``                          ``maps_list``
``map_info``           ``GET /maps/{name}``                   ``maps/<name>``
``map_image``          ``GET /maps/{map_id}/image.png``       ``maps/<map_id>/image``
``map_update``         ``POST /maps/{name}/updates``          ``maps/<name>/updates``
``path_validate``      ``POST /paths/validate``               ``paths/validate``
=====================  =====================================  ==========================
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any, Literal

from pydantic import BaseModel

from service import models

__all__ = [
    "MAPS",
    "MAPS_LIST",
    "MAP_ID",
    "MAP_IMAGE",
    "MAP_INFO",
    "MAP_NAME",
    "MAP_NAME_OR_ID",
    "MAP_UPDATE",
    "OPERATIONS",
    "PATH_VALIDATE",
    "PLAN",
    "PLAN_BATCH",
    "Operation",
    "PathParameter",
    "by_name",
    "on_http",
]

_PARAMETER = re.compile(r"\{(\w+)\}")


@dataclass(frozen=True, slots=True)
class PathParameter:
    """A ``{name}`` of an operation's path and key."""

    name: str
    description: str
    pattern: str
    """A regular expression its value matches (documented; the handler checks it)."""


@dataclass(frozen=True, slots=True)
class Operation:
    """One operation of the service, as every transport serves it."""

    name: str
    """Its label: :attr:`Call.route <service.handler.Call.route>`, metrics and logs."""
    method: Literal["GET", "POST"]
    """``POST``: it takes a body (JSON, or multipart map files). ``GET``: none; its
    query parameters are handed to the handler as a JSON object instead."""
    path: str
    """Its HTTP path, ``{name}`` for each path parameter."""
    key: str
    """Its zenoh key under ``<prefix>/``, with the same ``{name}`` parameters as ``path``."""
    summary: str
    """One line, for the OpenAPI document."""
    tag: str
    """Its group in the OpenAPI document."""
    request: type[BaseModel] | None
    """What its body (``POST``) or query parameters (``GET``) are validated against."""
    answer: Any
    """The type of its answer (a TypedDict), or ``None`` for a PNG."""
    errors: tuple[int, ...]
    """The HTTP statuses of the failures it may answer (documented in OpenAPI)."""
    parameters: tuple[PathParameter, ...] = ()

    def __post_init__(self) -> None:
        names = [parameter.name for parameter in self.parameters]
        if _PARAMETER.findall(self.path) != names or _PARAMETER.findall(self.key) != names:
            raise ValueError(f"{self.name}: path {self.path!r} and key {self.key!r} must have "
                             f"the parameters {names}, in order")  # fmt: skip

    def serves_path(self, path: str) -> bool:
        """Whether ``path`` is this operation's (a parameter: any one segment; a trailing
        ``/`` allowed)."""
        parts = _PARAMETER.split(self.path)  # literal, name, literal, name, ..., literal
        pattern = "".join(
            re.escape(part) if i % 2 == 0 else "[^/]+" for i, part in enumerate(parts)
        )
        return re.fullmatch(pattern + "/?", path) is not None

    @property
    def takes_body(self) -> bool:
        return self.method == "POST"

    @property
    def media_type(self) -> str:
        """What its answer is (the handler's :class:`~service.handler.Reply` says it too)."""
        return "image/png" if self.answer is None else "application/json"

    @property
    def key_expression(self) -> str:
        """Its key with ``*`` for each parameter: what its zenoh queryable is declared on."""
        return _PARAMETER.sub("*", self.key)

    def key_parameters(self, key: str, prefix: str) -> dict[str, str]:
        """The path parameters of ``key``, a key under ``prefix`` that matched this one."""
        chunks = key.removeprefix(prefix.rstrip("/") + "/").split("/")
        return {
            match.group(1): chunks[index] if index < len(chunks) else ""
            for index, chunk in enumerate(self.key.split("/"))
            if (match := _PARAMETER.fullmatch(chunk)) is not None
        }


MAP_ID = PathParameter("map_id", "SHA-256 hex", "^[0-9a-f]{64}$")
MAP_NAME_OR_ID = PathParameter(
    "name",
    "A named map's name (its latest version), or a map_id (64 hex digits)",
    "^([0-9a-f]{64}|[A-Za-z0-9._-]{1,64})$",
)
MAP_NAME = PathParameter("name", "A named map's name", models.MAP_NAME_PATTERN)
_BODY_ERRORS = (401, 404, 413, 422, 503)

PLAN = Operation(
    "plan",
    "POST",
    "/plan",
    "plan",
    summary="Plan a path on a collision probability grid map",
    tag="plan",
    request=models.PlanRequest,
    answer=models.PlanResponse,
    errors=_BODY_ERRORS,
)
PLAN_BATCH = Operation(
    "plan_batch",
    "POST",
    "/plan/batch",
    "plan/batch",
    summary="Plan many paths on one map, in parallel: a fleet's batch",
    tag="plan",
    request=models.BatchRequest,
    answer=models.BatchResponse,
    errors=_BODY_ERRORS,
)
MAPS = Operation(
    "maps",
    "POST",
    "/maps",
    "maps",
    summary="Build (or find in the cache) a collision probability grid map",
    tag="maps",
    request=models.MapsRequest,
    answer=models.MapsResponse,
    errors=_BODY_ERRORS,
)
MAPS_LIST = Operation(
    "maps_list",
    "GET",
    "/maps",
    "maps_list",
    summary="The maps now cached, with their CPGMs",
    tag="maps",
    request=None,
    answer=models.MapList,
    errors=(401, 422, 503),
)
MAP_INFO = Operation(
    "map_info",
    "GET",
    "/maps/{name}",
    "maps/{name}",
    summary="Metadata of a named map's latest version, or of a cached map by its map_id",
    tag="maps",
    request=None,
    answer=models.NamedMapInfo | models.MapInfo,
    errors=(401, 404, 422, 503),
    parameters=(MAP_NAME_OR_ID,),
)
MAP_IMAGE = Operation(
    "map_image",
    "GET",
    "/maps/{map_id}/image.png",
    "maps/{map_id}/image",
    summary="A picture of a cached map, or of one of its CPGMs' layers (y up)",
    tag="maps",
    request=models.ImageRequest,
    answer=None,
    errors=(401, 404, 422, 503),
    parameters=(MAP_ID,),
)

MAP_UPDATE = Operation(
    "map_update",
    "POST",
    "/maps/{name}/updates",
    "maps/{name}/updates",
    summary="Patch a named map: its next version, every cached CPGM updated in place",
    tag="maps",
    request=models.UpdateRequest,
    answer=models.UpdateResponse,
    errors=(401, 404, 409, 413, 422, 503),
    parameters=(MAP_NAME,),
)
PATH_VALIDATE = Operation(
    "path_validate",
    "POST",
    "/paths/validate",
    "paths/validate",
    summary="Is a path still valid on a map (Nav2's IsPathValid)",
    tag="plan",
    request=models.ValidateRequest,
    answer=models.ValidateResponse,
    errors=_BODY_ERRORS,
)

OPERATIONS: tuple[Operation, ...] = (
    PLAN,
    PLAN_BATCH,
    PATH_VALIDATE,
    MAPS,
    MAPS_LIST,
    MAP_INFO,
    MAP_IMAGE,
    MAP_UPDATE,
)
"""Every operation, in the order the OpenAPI document lists them."""

_BY_NAME = {operation.name: operation for operation in OPERATIONS}


def by_name(name: str) -> Operation | None:
    """The operation called ``name``, if there is one."""
    return _BY_NAME.get(name)


def on_http(method: str, path: str) -> Operation | None:
    """The operation ``method path`` is a request of, if any (a trailing ``/`` is allowed)."""
    return next(
        (
            operation
            for operation in OPERATIONS
            if operation.method == method and operation.serves_path(path)
        ),
        None,
    )
