"""Settings: the SPEC's defaults, and CPGM_* environment variables."""

from __future__ import annotations

import os
from pathlib import Path

import pydantic
import pytest

from service.settings import Settings


def test_the_defaults_are_the_embedded_peer_of_the_spec() -> None:
    settings = Settings()
    # SPEC section 4: peer mode, listening on tcp/127.0.0.1:7447, multicast scouting off.
    assert settings.zenoh_enabled is True
    assert settings.zenoh_mode == "peer"
    assert settings.zenoh_listen == ["tcp/127.0.0.1:7447"]
    assert settings.zenoh_connect == []
    assert settings.zenoh_multicast_scouting is False
    assert settings.zenoh_prefix == "cpgm"
    assert settings.zenoh_config is None
    # Issue 3: a 1 GiB cache, one planning thread per core, no key.
    assert settings.cache_bytes == 1 << 30
    assert settings.workers == (os.cpu_count() or 1)
    assert settings.api_key is None
    assert (settings.http_host, settings.http_port) == ("127.0.0.1", 8000)


def test_environment_variables_set_every_kind_of_field(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("CPGM_HTTP_PORT", "18080")
    monkeypatch.setenv("CPGM_ZENOH_MODE", "client")
    monkeypatch.setenv("CPGM_ZENOH_CONNECT", '["tcp/10.0.0.2:7447", "tcp/10.0.0.3:7447"]')
    monkeypatch.setenv("CPGM_ZENOH_MULTICAST_SCOUTING", "true")
    monkeypatch.setenv("CPGM_ZENOH_CONFIG", "/etc/cpgm/zenoh.json5")
    monkeypatch.setenv("CPGM_WORKERS", "3")
    monkeypatch.setenv("CPGM_CACHE_BYTES", "1048576")
    monkeypatch.setenv("CPGM_API_KEY", "s3cret")
    monkeypatch.setenv("CPGM_UNRELATED_THING", "ignored")
    settings = Settings()
    assert settings.http_port == 18080
    assert settings.zenoh_mode == "client"
    assert settings.zenoh_connect == ["tcp/10.0.0.2:7447", "tcp/10.0.0.3:7447"]
    assert settings.zenoh_multicast_scouting is True
    assert settings.zenoh_config == Path("/etc/cpgm/zenoh.json5")
    assert settings.workers == 3
    assert settings.cache_bytes == 1 << 20
    assert settings.api_key is not None
    assert settings.api_key.get_secret_value() == "s3cret"
    assert "s3cret" not in repr(settings)


@pytest.mark.parametrize(
    ("name", "value"),
    [
        ("CPGM_ZENOH_MODE", "router-ish"),
        ("CPGM_WORKERS", "0"),
        ("CPGM_QUEUE_LIMIT", "-1"),
        ("CPGM_HTTP_PORT", "70000"),
        ("CPGM_ZENOH_LISTEN", "tcp/127.0.0.1:7447"),  # not a JSON list
        ("CPGM_MAX_TIMEOUT_MS", "0"),
        ("CPGM_LOG_FORMAT", "xml"),
    ],
)
def test_bad_values_fail_at_startup(monkeypatch: pytest.MonkeyPatch, name: str, value: str) -> None:
    monkeypatch.setenv(name, value)
    with pytest.raises((pydantic.ValidationError, ValueError)):
        Settings()


def test_keyword_arguments_win_over_the_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("CPGM_WORKERS", "7")
    assert Settings(workers=2).workers == 2


def test_settings_are_frozen() -> None:
    with pytest.raises(pydantic.ValidationError):
        Settings().workers = 5  # type: ignore[misc]
