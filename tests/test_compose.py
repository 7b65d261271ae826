"""compose.yaml's Redis: the command it runs is valid for redis-server and durable."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import redis
import yaml

from tests.paths import REPO
from tests.support.redis import RedisServer


def _compose() -> dict[str, Any]:
    loaded = yaml.safe_load((REPO / "compose.yaml").read_text())
    assert isinstance(loaded, dict)
    return loaded


def test_planners_use_the_redis_service() -> None:
    compose = _compose()
    services = compose["services"]
    planners = [name for name in services if name.startswith("planner-")]
    assert len(planners) >= 2
    for name in planners:
        assert services[name]["environment"]["CPGM_STORE_URL"] == "redis://redis:6379/0"
        assert "redis" in services[name]["depends_on"]
    volumes = services["redis"]["volumes"]
    assert volumes == ["redis-data:/data"]
    assert "redis-data" in compose["volumes"]
    # Not published on the host: only the planners reach it.
    assert "ports" not in services["redis"]


def test_redis_command_runs_with_an_aof_fsynced_always(tmp_path: Path) -> None:
    """redis-server started with compose's own arguments (its --dir moved to a temp dir)."""
    command = _compose()["services"]["redis"]["command"]
    assert command[0] == "redis-server"
    args = list(command[1:])
    options = {args[i].removeprefix("--"): args[i + 1] for i in range(0, len(args), 2)}
    assert options.pop("dir") == "/data"
    server = RedisServer(tmp_path)
    server.extra = options
    with server, redis.Redis.from_url(server.url, socket_timeout=5) as client:
        config = client.config_get("*")
        assert config["appendonly"] == "yes"
        assert config["appendfsync"] == "always"
        assert config["save"] == ""
        client.set("k", "v")
    assert list(tmp_path.glob("appendonlydir/*.aof"))
