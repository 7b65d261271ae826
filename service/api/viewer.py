"""``GET /viewer`` (the viewer page), ``GET /viewer/static/{asset}`` (its files) and ``GET /``.

The page and its files are not behind the API key: they hold no data, and the
page sends the key with every API call it makes. The files are a fixed set,
read once from the installed package, so no request can name anything else.
Every answer carries a Content-Security-Policy that lets the page reach its
own origin only: on an offline robot network nothing may depend on another
host, and a page that could reach one might leak maps to it.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from importlib.resources import files

from fastapi import APIRouter, Request, Response
from fastapi.responses import RedirectResponse
from starlette.exceptions import HTTPException

__all__ = ["CONTENT_SECURITY_POLICY", "router"]

CONTENT_SECURITY_POLICY = (
    "default-src 'none'; script-src 'self'; style-src 'self'; img-src 'self' data: blob:; "
    "connect-src 'self'; base-uri 'none'; form-action 'none'; frame-ancestors 'none'"
)

_MEDIA_TYPES = {
    ".html": "text/html; charset=utf-8",
    ".js": "text/javascript; charset=utf-8",
    ".css": "text/css; charset=utf-8",
}


@dataclass(frozen=True, slots=True)
class _Asset:
    body: bytes
    media_type: str
    etag: str


def _load_assets() -> dict[str, _Asset]:
    assets = {}
    for entry in files("service.viewer").iterdir():
        suffix = "." + entry.name.rsplit(".", 1)[-1]
        if entry.is_file() and suffix in _MEDIA_TYPES:
            body = entry.read_bytes()
            etag = '"' + hashlib.sha256(body).hexdigest()[:32] + '"'
            assets[entry.name] = _Asset(body, _MEDIA_TYPES[suffix], etag)
    return assets


_ASSETS = _load_assets()
_PAGE = "index.html"

router = APIRouter(include_in_schema=False)


def _serve(request: Request, name: str) -> Response:
    asset = _ASSETS.get(name)
    if asset is None:
        # The app's handler answers it as every unknown route: the error body, counted.
        raise HTTPException(status_code=404)
    headers = {
        "Content-Security-Policy": CONTENT_SECURITY_POLICY,
        "X-Content-Type-Options": "nosniff",
        "Referrer-Policy": "no-referrer",
        # Revalidated on every load, so a new release is picked up at once.
        "Cache-Control": "no-cache",
        "ETag": asset.etag,
    }
    if request.headers.get("if-none-match") == asset.etag:
        return Response(status_code=304, headers=headers)
    return Response(asset.body, media_type=asset.media_type, headers=headers)


@router.get("/")
async def root() -> RedirectResponse:
    # Relative, so that the page also works behind a proxy that adds a path prefix.
    return RedirectResponse("viewer", status_code=307)


@router.get("/viewer")
async def page(request: Request) -> Response:
    return _serve(request, _PAGE)


@router.get("/viewer/")
async def page_with_slash() -> RedirectResponse:
    # The page's URLs are relative to /viewer. Relative, never built from the Host
    # header (Starlette's own slash redirect is: Location: http://<any Host>/viewer).
    return RedirectResponse("../viewer", status_code=307)


@router.get("/viewer/static/{asset}")
async def asset(request: Request, asset: str) -> Response:
    return _serve(request, asset)
