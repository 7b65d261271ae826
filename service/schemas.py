"""Generate ``schemas/*.json`` from the wire models: ``python -m service.schemas schemas``.

The files are never edited by hand; a test fails when they differ from the models.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any, Literal

from pydantic import TypeAdapter

from service import models

__all__ = ["SCHEMAS", "render", "write"]

Mode = Literal["validation", "serialization"]

SCHEMAS: dict[str, tuple[Any, Mode]] = {
    "plan_request.json": (models.PlanRequest, "validation"),
    "plan_response.json": (models.PlanResponse, "serialization"),
    "batch_request.json": (models.BatchRequest, "validation"),
    "batch_response.json": (models.BatchResponse, "serialization"),
    "maps_request.json": (models.MapsRequest, "validation"),
    "maps_response.json": (models.MapsResponse, "serialization"),
    "map_info.json": (models.MapInfo, "serialization"),
    "named_map_info.json": (models.NamedMapInfo, "serialization"),
    "update_request.json": (models.UpdateRequest, "validation"),
    "update_response.json": (models.UpdateResponse, "serialization"),
    "validate_request.json": (models.ValidateRequest, "validation"),
    "validate_response.json": (models.ValidateResponse, "serialization"),
    "error.json": (models.ErrorBody, "serialization"),
}


def render(model: Any, mode: Mode) -> str:
    """The JSON Schema (2020-12) of ``model`` (a request model or an answer type) as text."""
    schema: dict[str, Any] = {"$schema": "https://json-schema.org/draft/2020-12/schema"}
    schema.update(TypeAdapter(model).json_schema(mode=mode))
    return json.dumps(schema, indent=2, sort_keys=True) + "\n"


def write(directory: Path) -> list[Path]:
    directory.mkdir(parents=True, exist_ok=True)
    written = []
    for name, (model, mode) in SCHEMAS.items():
        path = directory / name
        path.write_text(render(model, mode))
        written.append(path)
    return written


if __name__ == "__main__":
    for path in write(Path(sys.argv[1] if len(sys.argv) > 1 else "schemas")):
        print(path)
