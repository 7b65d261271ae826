"""``/docs`` and ``/redoc`` work on a network without internet: the service serves every asset.

Two checks. What the pages serve (HTML, scripts, style sheet, icon), read
through the ASGI app: the pages and the style sheet name no other host, and the
scripts mention other hosts only as text (links, error messages, schema
identifiers), never the CDN, font or validator URLs they would load. Then a real
Chromium opens both pages on a real server with every request to another host
refused and recorded: none is made, and both pages render the API.
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from pathlib import Path
from urllib.parse import urljoin, urlsplit

import pytest
from playwright.sync_api import Route, sync_playwright

from service.api import create_app, docs
from tests.support.app import AppClient
from tests.support.live import LiveServer
from tests.support.settings import make_settings

PAGES = ("/docs", "/redoc")
CHROMIUM = Path("/usr/bin/chromium")
WAIT_MS = 60_000

# An absolute or scheme-relative URL in HTML or CSS: any of them would reach another host.
OTHER_HOST = re.compile(r"""(?:https?:)?//[A-Za-z0-9.-]+\.[A-Za-z]{2,}""")
REFERENCE = re.compile(r"""(?:src|href|spec-url)="([^"]+)"|\burl: ?'([^']+)'""")
CSS_URL = re.compile(r"""url\(\s*["']?([^"')]*)""")
SCRIPT_HOST = re.compile(rb"https?://([A-Za-z0-9.-]+)")

TEXT_ONLY_HOSTS = {
    # XML namespaces (createElementNS) and JSON Schema / OpenAPI dialect identifiers.
    "www.w3.org",
    "json-schema.org",
    "spec.openapis.org",
    "raw.githubusercontent.com",  # the $id of ajv's $data meta-schema
    # Links in error messages, deprecation notices, licence texts and the UI's own links.
    "github.com",
    "git.io",
    "fb.me",
    "reactjs.org",
    "redux.js.org",
    "marked.js.org",
    "stackoverflow.com",
    "redocly.com",
    "swagger.io",
    "spdx.org",
    "vladimirgorej.com",
    "datatracker.ietf.org",
    "www.rfc-editor.org",
    # Example values Swagger UI generates for string formats (uri, hostname...).
    "example.com",
    "api.",
    "base",  # new URL(path, "http://base"): a dummy base to parse a relative path
    # Profile and tag links the Markdown linkifier builds for @mentions and #hashtags.
    "twitter.com",
    "www.facebook.com",
    "instagram.com",
    "www.tiktok.com",
    "soundcloud.com",
}
"""Hosts the bundled scripts name without loading anything from them (fastapi-offline 1.7.7).

A new host here after an upgrade of fastapi-offline needs a look: does the page load it?
"""

LOADED_BY_DEFAULT = {"cdn.redoc.ly", "validator.swagger.io", "fonts.googleapis.com"}
"""What the stock pages load from the internet: never named by what the service serves."""


@pytest.fixture(scope="module")
def app() -> Iterator[AppClient]:
    client = AppClient(create_app(make_settings(zenoh_enabled=False)))
    try:
        yield client
    finally:
        client.close()


def references(html: str) -> list[str]:
    return [a or b for a, b in REFERENCE.findall(html)]


@pytest.mark.parametrize("page", PAGES)
def test_the_page_names_no_other_host_and_every_asset_it_loads_is_served(
    app: AppClient, page: str
) -> None:
    response = app.get(page)
    assert response.status_code == 200
    assert response.headers["content-type"].startswith("text/html")
    html = response.text
    assert OTHER_HOST.findall(html) == []
    loaded = references(html)
    assert "/openapi.json" in loaded
    assert len(loaded) >= 3  # the document, a script, the icon (and Swagger UI's style sheet)
    for url in loaded:
        assert url.startswith("/"), url
        assert not url.startswith("//"), url
        asset = app.get(url)
        assert asset.status_code == 200, url
        if url.endswith(".css"):
            check_style_sheet(asset.text)
        if url.endswith(".js"):
            check_script(url, asset.content)


def test_swagger_ui_is_told_not_to_use_the_online_validator(app: AppClient) -> None:
    assert '"validatorUrl": null' in app.get("/docs").text


def check_style_sheet(css: str) -> None:
    assert "@import" not in css
    for url in CSS_URL.findall(css):
        assert url.startswith("data:") or "//" not in url, url


def check_script(url: str, content: bytes) -> None:
    hosts = {host.decode() for host in SCRIPT_HOST.findall(content)}
    assert hosts <= TEXT_ONLY_HOSTS, f"{url} names new hosts: {sorted(hosts - TEXT_ONLY_HOSTS)}"
    assert not hosts & LOADED_BY_DEFAULT


def test_the_two_internet_urls_of_the_package_are_the_ones_replaced() -> None:
    # The package's own files still hold them: the replacements are not dead code.
    package = docs.ASSET_DIRECTORY
    assert docs.SWAGGER_VALIDATOR in package.joinpath("swagger-ui-bundle.js").read_bytes()
    assert docs.REDOC_CDN_LOGO in package.joinpath("redoc.standalone.js").read_bytes()
    assert docs.SWAGGER_VALIDATOR not in docs.asset_bytes("swagger-ui-bundle.js")
    assert docs.REDOC_CDN_LOGO not in docs.asset_bytes("redoc.standalone.js")


def test_an_unknown_asset_is_a_404_in_the_error_shape(app: AppClient) -> None:
    response = app.get("/docs/assets/nothing.js")
    assert response.status_code == 404
    assert response.json()["error"]["code"] == "NOT_FOUND"


def test_the_pages_render_in_a_browser_that_reaches_no_other_host(tmp_path: Path) -> None:
    if not CHROMIUM.exists():
        pytest.fail(f"{CHROMIUM} is missing: install Debian's chromium (make test needs it)")
    server = LiveServer(tmp_path, env={"CPGM_ZENOH_ENABLED": "false"}, workers=1)
    elsewhere: list[str] = []
    failures: list[str] = []
    try:
        server.wait_listening()
        operations = sum(len(item) for item in server.get("/openapi.json").json()["paths"].values())
        with sync_playwright() as playwright:
            browser = playwright.chromium.launch(
                executable_path=str(CHROMIUM),
                headless=True,
                args=["--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
                      "--disable-background-networking", "--disable-component-update"],
            )  # fmt: skip
            context = browser.new_context()

            def only_the_service(route: Route) -> None:
                if urlsplit(route.request.url).netloc == urlsplit(server.url).netloc:
                    route.continue_()
                else:
                    elsewhere.append(route.request.url)
                    route.abort()

            context.route("**/*", only_the_service)
            page = context.new_page()
            page.on("pageerror", lambda error: failures.append(str(error)))
            page.on(
                "requestfailed", lambda request: failures.append(f"{request.url} {request.failure}")
            )

            def open_page(path: str) -> None:
                # Chromium asks for the favicon on its own time, after the load: leaving the
                # page before its answer (a loaded machine) would abort it and count as failed.
                with page.expect_response(lambda answer: "favicon" in answer.url, timeout=WAIT_MS):
                    page.goto(urljoin(server.url, path))

            open_page("/docs")
            page.wait_for_function(
                f"document.querySelectorAll('.opblock').length >= {operations}", timeout=WAIT_MS
            )
            # Likewise for any other request still in flight.
            page.wait_for_load_state("networkidle", timeout=WAIT_MS)
            open_page("/redoc")
            page.locator("h2", has_text="Plan a path on a collision probability grid map").wait_for(
                timeout=WAIT_MS
            )
            page.wait_for_load_state("networkidle", timeout=WAIT_MS)
            browser.close()
    finally:
        server.stop()
    assert elsewhere == []
    assert failures == []
