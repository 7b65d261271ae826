"""The HTTP transport: a FastAPI app over the shared :class:`~service.handler.PlanningService`.

- :mod:`service.api.app`: :func:`create_app`, the lifespan that runs the
  service's runtime, the error handlers and the OpenAPI document.
- :mod:`service.api.deps`: what routes share: the runtime, the API key, the
  request id, and :func:`~service.api.deps.answer`, the one way a route reaches
  the handler (through :mod:`service.admission`).
- :mod:`service.api.routes`: a route for each operation of
  :data:`service.operations.OPERATIONS` (planning and maps), generated.
- The HTTP-only routers: :mod:`~service.api.ops` (health, readiness, metrics),
  :mod:`~service.api.docs` (Swagger UI, ReDoc), :mod:`~service.api.viewer`.
"""

from service.api.app import create_app

__all__ = ["create_app"]
