"""docs/api.md is the contract the code serves: routes, queryables, fields, defaults, codes.

Every check compares the page with the running code (the app's routes and
OpenAPI document, the models, the error table, the zenoh keys), in both
directions: nothing served is undocumented, nothing documented is not served.
"""

from __future__ import annotations

import json
import re
from functools import cache
from typing import Any

import pydantic_core
import pytest
from pydantic import BaseModel
from starlette.routing import BaseRoute, Route

from service import models
from service.api import create_app
from service.errors import ERROR_TABLE, INTERNAL_ERROR
from service.operations import OPERATIONS
from service.settings import environment_names
from tests.paths import REPO

API_DOC = (REPO / "docs" / "api.md").read_text()
REQUEST_MODELS = tuple(
    operation.request
    for operation in OPERATIONS
    if operation.takes_body and operation.request is not None
)
"""The body models of the routes: every model they are made of is a request's."""
QUERY_MODEL = models.ImageRequest
"""Documented like a body model: the query parameters of the image route."""
ROUTE_HEADING = re.compile(r"^### `([A-Z]+) (/\S*)`$", re.M)
MODEL_HEADING = re.compile(r"^#### `(\w+)`$", re.M)
FIELD_ROW = re.compile(r"^\| `(\w+)` \| [^|]* \| ([^|]*) \|", re.M)


@cache
def openapi() -> dict[str, Any]:
    document: dict[str, Any] = create_app().openapi()
    return document


def section(title: str) -> str:
    """The text under the heading ``title`` (any level), up to the next heading as high."""
    match = re.search(rf"^(#+) {re.escape(title)}$", API_DOC, re.M)
    assert match is not None, f"docs/api.md has no section {title!r}"
    level = len(match.group(1))
    rest = API_DOC[match.end() :]
    end = re.search(rf"^#{{1,{level}}} ", rest, re.M)
    return rest if end is None else rest[: end.start()]


def field_tables() -> dict[str, dict[str, str]]:
    """Model name -> {field: its default (requests) or presence (answers) column}."""
    tables: dict[str, dict[str, str]] = {}
    headings = list(MODEL_HEADING.finditer(API_DOC))
    for heading, following in zip(headings, [*headings[1:], None], strict=True):
        body = API_DOC[heading.end() : following.start() if following else len(API_DOC)]
        body = re.split(r"^#{1,3} ", body, maxsplit=1, flags=re.M)[0]
        name = heading.group(1)
        assert name not in tables, f"docs/api.md documents {name} twice"
        tables[name] = {field: column.strip() for field, column in FIELD_ROW.findall(body)}
    return tables


def request_side() -> set[str]:
    """The models requests are made of (validated), as opposed to the answers' (serialised)."""
    names = {QUERY_MODEL.__name__}
    for model in REQUEST_MODELS:
        names.add(model.__name__)
        names.update(model.model_json_schema(mode="validation").get("$defs", {}))
    return names


def served_routes(routes: list[BaseRoute]) -> set[tuple[str, str]]:
    """(method, path) of every route, in included routers too (FastAPI keeps those apart)."""
    served = set()
    for route in routes:
        included = getattr(route, "original_router", None)  # routers are included unprefixed
        if included is not None:
            served |= served_routes(included.routes)
        elif isinstance(route, Route):
            methods = set(route.methods or ()) - {"HEAD"}
            served.update((method, route.path) for method in methods)
    return served


def test_every_route_is_documented_and_every_documented_route_exists() -> None:
    served = served_routes(create_app().routes)
    assert ("POST", "/plan") in served
    documented = set(ROUTE_HEADING.findall(API_DOC))
    assert documented == served
    in_openapi = {
        (method.upper(), path)
        for path, operations in openapi()["paths"].items()
        for method in operations
    }
    assert in_openapi <= documented


def test_each_route_lists_the_statuses_its_openapi_entry_documents() -> None:
    for path, operations in openapi()["paths"].items():
        for method, operation in operations.items():
            text = section(f"`{method.upper()} {path}`")
            listed = re.search(r"Statuses: (.*?)\.(?:\s|$)", text, re.S)
            assert listed is not None, f"{method.upper()} {path}: no 'Statuses: ...' sentence"
            statuses = set(re.findall(r"\b[1-5]\d\d\b", listed.group(1)))
            assert statuses == set(operation["responses"]), (method, path, statuses)


def test_every_zenoh_queryable_is_documented() -> None:
    rows = re.findall(r"^\| `<prefix>/([^`]+)` \|", section("Zenoh"), re.M)
    keys = [re.sub(r"\{(\w+)\}", r"<\1>", operation.key) for operation in OPERATIONS]
    assert sorted(rows) == sorted(keys)


def test_every_model_has_a_field_table_with_exactly_its_fields() -> None:
    schemas = openapi()["components"]["schemas"]
    tables = field_tables()
    assert set(tables) == {*schemas, QUERY_MODEL.__name__}
    for name, schema in schemas.items():
        assert set(tables[name]) == set(schema.get("properties", {})), name
    query = QUERY_MODEL.model_json_schema()["properties"]
    assert set(tables[QUERY_MODEL.__name__]) == set(query)


def test_the_image_routes_query_parameters_are_the_documented_model() -> None:
    operation = openapi()["paths"]["/maps/{map_id}/image.png"]["get"]
    parameters = {p["name"] for p in operation["parameters"] if p["in"] == "query"}
    assert parameters == set(QUERY_MODEL.model_fields)


@pytest.mark.parametrize("name", sorted(request_side()))
def test_request_defaults_are_the_models(name: str) -> None:
    model: type[BaseModel] = getattr(models, name)
    documented = field_tables()[name]
    for field, info in model.model_fields.items():
        column = documented[field]
        if info.is_required():
            assert column == "required", (name, field, column)
            continue
        literal = re.fullmatch(r"`(.+)`", column)
        assert literal is not None, f"{name}.{field}: write the default as `json`, not {column!r}"
        written = json.loads(literal.group(1))
        default = info.get_default(call_default_factory=True)
        if isinstance(default, BaseModel):
            assert written == {}, (name, field)  # "{}": the object of its own defaults
            assert default == type(default)(), (name, field)
        else:
            assert written == pydantic_core.to_jsonable_python(default), (name, field)


def test_answer_fields_say_whether_every_answer_has_them() -> None:
    schemas = openapi()["components"]["schemas"]
    tables = field_tables()
    for name in set(schemas) - request_side():
        required = set(schemas[name].get("required", []))
        for field, column in tables[name].items():
            assert (column == "always") == (field in required), (name, field, column)


def test_every_error_code_is_documented_with_its_status() -> None:
    rows = re.findall(r"^\| `([A-Z_]+)` \| (\d{3}) \|", section("Errors"), re.M)
    documented = {code: int(status) for code, status in rows}
    assert len(documented) == len(rows), "a code is listed twice"
    assert documented == dict([*ERROR_TABLE.values(), INTERNAL_ERROR])


def test_every_setting_named_is_a_setting() -> None:
    named = set(re.findall(r"`(CPGM_[A-Z_]+)`", API_DOC))
    assert named
    assert named <= {name for name, _ in environment_names()}
