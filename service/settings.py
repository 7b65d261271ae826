"""Service settings, read from ``CPGM_*`` environment variables.

Settings that belong to one transport are grouped under it, and its group's
variables share its prefix: ``settings.zenoh.mode`` is ``CPGM_ZENOH_MODE``,
``settings.http.port`` is ``CPGM_HTTP_PORT``. List settings are JSON arrays,
e.g. ``CPGM_ZENOH_CONNECT='["tcp/10.0.0.2:7447"]'``.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any, Literal

from pydantic import Field, SecretStr, field_validator
from pydantic_settings import BaseSettings, SettingsConfigDict

__all__ = [
    "HttpSettings",
    "Ros2Settings",
    "Settings",
    "StoreSettings",
    "ZenohSettings",
    "environment_names",
]

GIB = 1 << 30
MIB = 1 << 20
STUCK_MARGIN_S = 30.0
"""Beyond CPGM_MAX_TIMEOUT_MS, what a request may spend on work no deadline stops (a CPGM
build, bounded by CPGM_MAX_CELLS; encoding its answer) before its worker counts as stuck."""


class HttpSettings(BaseSettings):
    """The HTTP transport (``CPGM_HTTP_*``)."""

    model_config = SettingsConfigDict(env_prefix="CPGM_HTTP_", extra="ignore", frozen=True)

    host: str = Field("127.0.0.1", description="HTTP bind address.")
    port: int = Field(8000, ge=0, le=65535, description="HTTP port (0 picks a free one).")
    keep_alive_timeout_s: float = Field(
        5.0, gt=0, description="An idle keep-alive connection is closed after it [s]."
    )
    header_timeout_s: float = Field(
        10.0,
        gt=0,
        description="A connection must send a request's whole headers within it [s] (408).",
    )
    max_header_bytes: int = Field(
        65_536, ge=1024, description="Longest request line and headers together [bytes] (400)."
    )
    body_timeout_s: float = Field(
        30.0, gt=0, description="A request body may pause this long between bytes [s] (408)."
    )


class ZenohSettings(BaseSettings):
    """The zenoh transport (``CPGM_ZENOH_*``)."""

    model_config = SettingsConfigDict(env_prefix="CPGM_ZENOH_", extra="ignore", frozen=True)

    enabled: bool = Field(True, description="Open a zenoh session and serve queryables.")
    mode: Literal["peer", "client", "router"] = Field("peer", description="Zenoh mode.")
    listen: list[str] = Field(
        default_factory=lambda: ["tcp/127.0.0.1:7447"], description="Zenoh listen endpoints."
    )
    connect: list[str] = Field(
        default_factory=list, description="Zenoh endpoints to connect to (routers, peers)."
    )
    multicast_scouting: bool = Field(False, description="Zenoh multicast scouting.")
    retry_max_ms: int = Field(
        1000,
        ge=200,
        description="Longest wait between two attempts to reach a connect endpoint [ms] "
        "(the first comes after 200 ms, each wait doubles up to this; zenoh never gives up).",
    )
    connect_timeout_s: float | None = Field(
        None,
        gt=0,
        description="Client mode: how long to wait at start for a router before exiting "
        "(status 3) for the supervisor to restart the service; unset: wait for ever.",
    )
    config: Path | None = Field(
        None,
        description="A zenoh JSON5 config file (TLS, ACL...); replaces the settings above "
        "except the key prefix.",
    )
    prefix: str = Field("cpgm", min_length=1, description="Key prefix of the queryables.")


class StoreSettings(BaseSettings):
    """The shared store (``CPGM_STORE_*``): Redis when ``url`` is set, else none.

    With no URL every replica keeps its maps to itself, as it always has; the
    other settings of the group are then unused.
    """

    model_config = SettingsConfigDict(env_prefix="CPGM_STORE_", extra="ignore", frozen=True)

    url: SecretStr | None = Field(
        None,
        description="redis://host:6379/0 (rediss:// for TLS), user and password in it or "
        "below; unset: no shared store.",
    )
    username: str | None = Field(
        None, description="Redis ACL user, when the URL has none (e.g. from a Secret)."
    )
    password: SecretStr | None = Field(
        None, description="Redis password, when the URL has none (e.g. from a Secret)."
    )
    tls_ca_file: Path | None = Field(
        None, description="CA bundle that signed the Redis server's certificate (rediss://)."
    )
    prefix: str = Field(
        "cpgm:",
        min_length=1,
        max_length=64,
        description="Prefix of every key the service reads or writes.",
    )
    connect_timeout_s: float = Field(
        1.0, gt=0, description="Longest wait to open a connection to Redis [s]."
    )
    timeout_s: float = Field(
        2.0, gt=0, description="Longest wait for one Redis command's answer [s]."
    )
    health_interval_s: float = Field(
        0.5,
        gt=0,
        description="While Redis answers, it is pinged this often; while it does not, "
        "reconnection is tried this often [s].",
    )
    retry_after_s: int = Field(2, ge=1, description="Retry-After of STORE_UNAVAILABLE answers [s].")
    follow_block_ms: int = Field(
        1000,
        ge=10,
        le=60_000,
        description="Longest XREAD BLOCK of a replica following the logs of its names "
        "[ms] (new entries wake it at once).",
    )
    log_keep: int = Field(
        10_000,
        ge=16,
        description="Records kept per name in its log (older ones are trimmed, never the "
        "newest with a stored grid).",
    )
    max_record_bytes: int = Field(
        64 * MIB, ge=1024, description="Largest log record taken back from Redis [bytes]."
    )

    @field_validator("url", "password", "username", "tls_ca_file", mode="before")
    @classmethod
    def _empty_is_unset(cls, value: object) -> object:
        # compose and Kubernetes pass an unset variable through as "".
        return None if value == "" else value


class Ros2Settings(BaseSettings):
    """The ROS 2 front end (``CPGM_ROS2_*``): rmw_zenoh on the zenoh session, docs/ros2.md."""

    model_config = SettingsConfigDict(env_prefix="CPGM_ROS2_", extra="ignore", frozen=True)

    enabled: bool = Field(False, description="Serve Nav2's planner actions over rmw_zenoh.")
    domain_id: int = Field(0, ge=0, le=232, description="ROS_DOMAIN_ID of the robot.")
    namespace: str = Field(
        "/", pattern=r"^/([A-Za-z_][A-Za-z0-9_]*(/[A-Za-z_][A-Za-z0-9_]*)*)?$",
        description="The node's namespace (its topics and actions are under it).",
    )  # fmt: skip
    node_name: str = Field(
        "cpgm_planner", pattern=r"^[A-Za-z_][A-Za-z0-9_]*$", description="The node's name."
    )
    distro: Literal["jazzy", "kilted"] = Field(
        "kilted", description="Whose nav2_msgs definitions (and so type hashes) to serve."
    )
    planners: dict[str, dict[str, Any]] = Field(
        default_factory=lambda: {"GridBased": {"robot": {"radius": 0.1}}},
        description="planner_id -> {robot, cpgm, planner} as in POST /plan; an empty "
        "planner_id takes the first.",
    )
    map_name: str = Field(
        "map",
        pattern=r"^[A-Za-z0-9._-]{1,64}$",
        description="The named map (live maps) the robot's map and map_updates topics feed.",
    )
    pose_topic: str = Field(
        "amcl_pose", min_length=1, description="Start pose topic for use_start=false."
    )
    result_timeout_s: float = Field(
        10.0, gt=0, description="How long a finished goal's result is kept for get_result [s]."
    )
    max_goals: int = Field(64, ge=1, description="Goals held at once, running or finished.")


class Settings(BaseSettings):
    """Every knob of the service; the README's settings table lists them."""

    model_config = SettingsConfigDict(env_prefix="CPGM_", extra="ignore", frozen=True)

    http: HttpSettings = Field(default_factory=HttpSettings)
    zenoh: ZenohSettings = Field(default_factory=ZenohSettings)
    store: StoreSettings = Field(default_factory=StoreSettings)
    ros2: Ros2Settings = Field(default_factory=Ros2Settings)

    workers: int = Field(
        default_factory=lambda: os.cpu_count() or 1, ge=1, description="Planning threads."
    )
    queue_limit: int = Field(
        64, ge=0, description="Requests that may wait for a worker before OVERLOADED."
    )
    cache_bytes: int = Field(384 * MIB, ge=0, description="Byte budget of the map and CPGM cache.")
    max_body_bytes: int = Field(64 * MIB, ge=1, description="Largest request body [bytes].")
    max_inflight_body_bytes: int = Field(
        128 * MIB,
        ge=1,
        description="Request body bytes held at once, all connections together; a request "
        "over it is refused unread (OVERLOADED).",
    )
    max_response_bytes: int = Field(
        64 * MIB,
        ge=1,
        description="Largest answer [bytes]; over it PAYLOAD_TOO_LARGE names the layers "
        "and encoding that fit.",
    )
    max_cells: int = Field(16_777_216, ge=1, description="Largest map [cells].")
    max_map_yaml_bytes: int = Field(
        65_536,
        ge=256,
        description="Largest map_server YAML part of a multipart upload [bytes].",
    )
    max_json_values: int = Field(
        262_144,
        ge=16,
        description="Most JSON values in a body besides the map's grid or data list "
        "(which max_cells bounds).",
    )
    max_request_id_length: int = Field(
        128,
        ge=8,
        description="Longest request id taken (X-Request-ID, zenoh attachment); a longer "
        "one, or one with characters outside [A-Za-z0-9._:-], is replaced by a new one.",
    )
    max_batch_tasks: int = Field(256, ge=1, description="Most tasks in one /plan/batch.")
    max_via_points: int = Field(64, ge=0, description="Most via points in one path.")
    max_goal_fields: int = Field(16, ge=0, description="Most goal_fields in one POST /maps.")
    goal_field_after: int = Field(
        20,
        ge=0,
        description="Plans to one goal (same map, robot, CPGM and planner) after which an idle "
        "worker builds its goal field on its own; 0: only on request (POST /maps goal_fields).",
    )
    goal_field_auto_max_bytes: int = Field(
        64 * MIB,
        ge=0,
        description="Largest goal field built on its own (9 bytes a cell: 64 MiB is ~2700^2 "
        "cells); larger maps get fields only on request.",
    )
    hot_goals_tracked: int = Field(
        4096,
        ge=1,
        description="Goals whose plans are counted for goal_field_after; past it the least "
        "recently planned is forgotten.",
    )
    max_patches: int = Field(
        256,
        ge=1,
        description="Most patches in one map update, and most obstacles in one plan.",
    )
    max_polygon_points: int = Field(
        1000,
        ge=3,
        description="Most points of one polygon patch or obstacle (the check that it does "
        "not cross itself is quadratic in them).",
    )
    data_dir: Path | None = Field(
        None,
        description="Where named maps and their versions are kept durable (each written and "
        "fsynced before it is acknowledged); unset: in memory only, lost on restart.",
    )
    snapshot_every: int = Field(
        100,
        ge=1,
        description="With data_dir, also store the whole grid of every n-th version of a "
        "named map, so that a restart replays at most n - 1 updates per name.",
    )
    max_timeout_ms: float = Field(
        60_000.0, gt=0, description="Upper bound of planner.timeout_ms (also used for null)."
    )
    shutdown_grace_s: float = Field(
        2.0,
        ge=0,
        description="After SIGTERM, the process ends within it [s]: searches still running "
        "shortly before its end are cancelled, and at its end the process exits even if a "
        "worker is stuck.",
    )
    stuck_worker_s: float | None = Field(
        None,
        gt=0,
        description="A worker busy with one request longer than this [s] is stuck: /readyz "
        "answers 503 until it is free. Unset: CPGM_MAX_TIMEOUT_MS plus 30 s (the longest a "
        "request may work, and a CPGM build).",
    )
    api_key: SecretStr | None = Field(
        None, description="When set, /plan and /maps require it (header X-API-Key)."
    )
    log_level: str = Field("INFO", description="Python logging level.")
    log_format: Literal["json", "text"] = Field("json", description="Log line format.")

    @property
    def stuck_after_s(self) -> float:
        """How long one request may keep a worker before that worker counts as stuck [s]."""
        if self.stuck_worker_s is not None:
            return self.stuck_worker_s
        return self.max_timeout_ms / 1e3 + STUCK_MARGIN_S

    @field_validator("api_key", mode="before")
    @classmethod
    def _empty_key_is_no_key(cls, value: object) -> object:
        # compose and Kubernetes pass an unset variable through as "": no key.
        return None if value == "" else value


def environment_names() -> Iterator[tuple[str, str]]:
    """Every setting as ``(environment variable, attribute path)``.

    >>> ("CPGM_HTTP_PORT", "http.port") in set(environment_names())
    True
    """
    for name, info in Settings.model_fields.items():
        group = info.annotation  # a transport's group of settings, or one setting
        if not (isinstance(group, type) and issubclass(group, BaseSettings)):
            yield f"CPGM_{name.upper()}", name
        else:
            for field in group.model_fields:
                yield f"CPGM_{name.upper()}_{field.upper()}", f"{name}.{field}"
