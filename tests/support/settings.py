"""Settings for one test service."""

from __future__ import annotations

from typing import Any

from service.settings import HttpSettings, Ros2Settings, Settings, ZenohSettings
from tests.support.net import zenoh_endpoint

__all__ = ["make_settings"]


def make_settings(**overrides: Any) -> Settings:
    """Settings with every field explicit, so that CPGM_* variables don't leak in.

    Overrides use the environment's names without the ``CPGM_`` prefix:
    ``make_settings(zenoh_enabled=False, workers=1)`` sets ``settings.zenoh.enabled``.
    """
    http: dict[str, Any] = {"host": "127.0.0.1", "port": 0}
    zenoh: dict[str, Any] = {
        "enabled": True,
        "mode": "peer",
        "listen": [zenoh_endpoint()],
        "connect": [],
        "multicast_scouting": False,
        "config": None,
        "prefix": "cpgm",
    }
    ros2: dict[str, Any] = {"enabled": False, "domain_id": 0, "namespace": "/"}
    values: dict[str, Any] = {
        "workers": 2,
        "queue_limit": 16,
        "cache_bytes": 1 << 30,
        "max_body_bytes": 256 << 20,
        "max_cells": 25_000_000,
        "max_timeout_ms": 60_000.0,
        "shutdown_grace_s": 2.0,
        "api_key": None,
        "log_level": "INFO",
        "log_format": "json",
    }
    for name, value in overrides.items():
        group, _, field = name.partition("_")
        if group == "http" and field in HttpSettings.model_fields:
            http[field] = value
        elif group == "zenoh" and field in ZenohSettings.model_fields:
            zenoh[field] = value
        elif group == "ros2" and field in Ros2Settings.model_fields:
            ros2[field] = value
        elif name in Settings.model_fields:
            values[name] = value
        else:
            raise TypeError(f"no setting {name!r}")
    return Settings(
        http=HttpSettings(**http), zenoh=ZenohSettings(**zenoh), ros2=Ros2Settings(**ros2), **values
    )
