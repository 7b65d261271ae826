"""The HTTP routes of :data:`service.operations.OPERATIONS`: one endpoint and OpenAPI entry each.

Every endpoint is the same: it makes the operation's :class:`~service.handler.Call`
and hands it to :func:`~service.api.deps.answer`. Bodies, query and path
parameters are validated by the handler (after the API key), with the models
of the operation, so their OpenAPI schemas are declared here rather than by
FastAPI's own parsing.
"""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, Request, Response
from pydantic import BaseModel

from service import models
from service.api.deps import ApiKey, RequestId, Runtime, answer, error_responses, request_body
from service.api.examples import BODY_EXAMPLES
from service.operations import OPERATIONS, Operation

__all__ = ["router"]


def _endpoint(operation: Operation) -> Any:
    async def endpoint(
        request: Request, runtime: Runtime, api_key: ApiKey = None, request_id: RequestId = None
    ) -> Response:
        return await answer(request, runtime, operation, api_key, request_id)

    endpoint.__name__ = operation.name  # the OpenAPI operationId's stem
    return endpoint


def _openapi_extra(operation: Operation) -> dict[str, Any]:
    """The body or query parameters and the path parameters of ``operation``'s entry."""
    extra: dict[str, Any] = {}
    if operation.takes_body and operation.request is not None:
        examples, upload = BODY_EXAMPLES.get(operation.name, ({}, {}))
        extra = request_body(operation.request, examples, upload)
    parameters = [
        {
            "name": parameter.name,
            "in": "path",
            "required": True,
            "description": parameter.description,
            "schema": {"type": "string", "pattern": parameter.pattern},
        }
        for parameter in operation.parameters
    ]
    if not operation.takes_body and operation.request is not None:
        parameters += _query_parameters(operation.request)
    if parameters:
        extra["parameters"] = parameters
    return extra


def _query_parameters(model: type[BaseModel]) -> list[dict[str, Any]]:
    schema = model.model_json_schema()
    return [
        {"name": name, "in": "query", "required": False, "schema": field}
        for name, field in schema["properties"].items()
    ]


def _responses(operation: Operation) -> dict[int | str, dict[str, Any]]:
    if operation.answer is None:  # a picture
        return {
            **error_responses(models.ErrorBody, *operation.errors),
            200: {"content": {operation.media_type: {}}, "description": "The PNG picture"},
        }
    return error_responses(operation.answer, *operation.errors)


router = APIRouter()
for _operation in OPERATIONS:
    router.add_api_route(
        _operation.path,
        _endpoint(_operation),
        methods=[_operation.method],
        summary=_operation.summary,
        tags=[_operation.tag],
        response_model=None,
        responses=_responses(_operation),
        openapi_extra=_openapi_extra(_operation),
    )
