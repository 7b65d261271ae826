"""The shared store: grids and named-map logs in Redis, so that replicas share one world.

Set ``CPGM_STORE_URL`` (``redis://host:6379/0``, ``rediss://`` for TLS) and every
replica writes the maps it is given and the versions of named maps through to
Redis, and reads there what it does not hold. With no URL nothing here runs.

Keys, all under ``CPGM_STORE_PREFIX`` (``cpgm:``)::

    grid:<map_id>    string  the canonical grid bytes (``encode_grid``); content-addressed
    log:<name>       stream  one entry per version, id ``<version>-0``, field ``record``
    name:<name>      hash    version (latest), map_id (its grid), snapshot (newest
                             version whose grid is stored)
    names            set     every name
    grids:<name>     zset    the versions of the name whose grid is stored
    where:<map_id>   string  "<name> <version>": the version that map_id is

A version is appended by one Lua script that checks "the latest is version - 1",
adds the entry with its explicit id, updates the hash, the index and the set, and
trims the log: atomically, so two replicas can never both write version 8. The
same append again (a retry after a lost answer) succeeds without a second entry.
Entry ids are versions, so "the records after version 7" is ``XRANGE (7-0 +`` and
following a name is ``XREAD BLOCK`` from its last version.

Everything read back is checked before use: a grid is read with ``GETRANGE`` up
to the encoded size of ``CPGM_MAX_CELLS`` (a longer value is refused unread
beyond it), decoded with the cell limit checked before decompression, and its
map_id recomputed from its content; a record longer than
``CPGM_STORE_MAX_RECORD_BYTES``, a name, version or id out of shape, is refused.
Refused values raise :class:`StoreCorrupt`, never reach a planner, and are
counted (``cpgm_store_requests{outcome="corrupt"}``).

Availability: every command has a bounded wait (``CPGM_STORE_CONNECT_TIMEOUT_S``,
``CPGM_STORE_TIMEOUT_S``). The first failure marks the store unavailable: from
then on calls fail at once with :class:`StoreUnavailable` (no caller waits out a
timeout again) while a background ping every ``CPGM_STORE_HEALTH_INTERVAL_S``
tries Redis; the first answer marks it available again and tells the listeners
(:meth:`SharedStore.on_change`), which catch up on what they missed.

The errors::

    service.errors.StoreUnavailable   Redis did not answer in time, refused us, or is
                                      known away (503 STORE_UNAVAILABLE, Retry-After)
    StoreError
    ├── StoreCorrupt        a value read back is not what this service writes
    └── AppendConflict      append of a version that is not the latest + 1 (``latest``)

The client is redis-py's asyncio client on an event loop thread of its own: a
slow answer never holds the HTTP event loop, and worker threads call the
synchronous methods, which wait for the loop with a bound. Single Redis (with
replicas or Sentinel) only: the append script touches keys of several names'
slots, which Redis Cluster would refuse.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import contextlib
import dataclasses
import json
import logging
import re
import ssl
import threading
import time
from collections.abc import Awaitable, Callable, Coroutine
from concurrent.futures import TimeoutError as FutureTimeout
from typing import Any, TypeVar
from urllib.parse import urlparse

import redis.asyncio as aioredis
from redis.asyncio.retry import Retry
from redis.backoff import NoBackoff
from redis.exceptions import (
    ConnectionError as RedisConnectionError,
)
from redis.exceptions import (
    NoPermissionError,
    ReadOnlyError,
    ResponseError,
)
from redis.exceptions import (
    TimeoutError as RedisTimeoutError,
)

import cpgm
from cpgm.errors import InvalidInput
from service.errors import StoreUnavailable
from service.metrics import ServiceMetrics
from service.settings import StoreSettings

__all__ = [
    "AppendConflict",
    "Head",
    "Record",
    "SharedStore",
    "StoreCorrupt",
    "StoreError",
    "StoreStatus",
    "StoreUnavailable",
    "grid_bound",
    "open_store",
]

log = logging.getLogger("cpgm.store")

T = TypeVar("T")

NAME = re.compile(r"[A-Za-z0-9._-]{1,64}")
_MAP_ID = re.compile(r"[0-9a-f]{64}")
_ENTRY_ID = re.compile(rb"([1-9][0-9]{0,17})-0")
_UNAVAILABLE = (RedisConnectionError, RedisTimeoutError, TimeoutError, OSError, ReadOnlyError)
# Records read in one XRANGE / XREAD, per name: a replica far behind catches up in rounds.
_READ_COUNT = 64
# How long close() waits for the loop to close the connections [s].
_CLOSE_S = 10.0
# Once unavailable, a sync call gives the loop this much more than the command bound.
_CALL_MARGIN_S = 0.5

_APPEND = """
local latest = tonumber(redis.call('HGET', KEYS[1], 'version') or '0')
local version = tonumber(ARGV[2])
if version ~= latest + 1 then
  -- The same append again (its answer was lost): done already, not a conflict.
  local entry = redis.call('XRANGE', KEYS[2], ARGV[2] .. '-0', ARGV[2] .. '-0')
  if version <= latest and #entry == 1 and entry[1][2][1] == 'record'
      and entry[1][2][2] == ARGV[3] then
    return {1, version}
  end
  return {0, latest}
end
redis.call('XADD', KEYS[2], ARGV[2] .. '-0', 'record', ARGV[3])
if ARGV[5] == '1' then
  redis.call('HSET', KEYS[1], 'version', version, 'map_id', ARGV[4], 'snapshot', version)
  redis.call('ZADD', KEYS[5], version, version)
else
  redis.call('HSET', KEYS[1], 'version', version, 'map_id', ARGV[4])
end
redis.call('SADD', KEYS[3], ARGV[1])
redis.call('SET', KEYS[4], ARGV[1] .. ' ' .. ARGV[2])
local snapshot = tonumber(redis.call('HGET', KEYS[1], 'snapshot') or '0')
local floor = version - tonumber(ARGV[6]) + 1
if snapshot > 0 and snapshot < floor then
  floor = snapshot
end
if floor > 1 then
  redis.call('XTRIM', KEYS[2], 'MINID', floor .. '-0')
  redis.call('ZREMRANGEBYSCORE', KEYS[5], '-inf', '(' .. floor)
end
return {1, version}
"""

# A snapshot of a version already appended: its grid is stored (before this runs).
_SNAPSHOT = """
local latest = tonumber(redis.call('HGET', KEYS[1], 'version') or '0')
local version = tonumber(ARGV[1])
if version > latest or version < 1 then
  return 0
end
local snapshot = tonumber(redis.call('HGET', KEYS[1], 'snapshot') or '0')
if version > snapshot then
  redis.call('HSET', KEYS[1], 'snapshot', version)
end
redis.call('ZADD', KEYS[2], version, version)
return 1
"""


class StoreError(Exception):
    """Base class of the shared store's errors."""


class StoreCorrupt(StoreError, ValueError):
    """A value read back from Redis is not one this service writes; it is never used."""

    def __init__(self, message: str, key: str) -> None:
        super().__init__(f"{message} (key {key})")
        self.key = key


class AppendConflict(StoreError):
    """The version appended is not the latest + 1; ``latest`` is the store's latest."""

    def __init__(self, name: str, version: int, latest: int) -> None:
        super().__init__(
            f"version {version} of {name!r} is not the next one: the latest is {latest}"
        )
        self.name = name
        self.version = version
        self.latest = latest


@dataclasses.dataclass(frozen=True, slots=True)
class Record:
    """One entry of a name's log: its version and the record's bytes (JSON, unparsed)."""

    name: str
    version: int
    data: bytes


@dataclasses.dataclass(frozen=True, slots=True)
class Head:
    """Where a name stands in the store."""

    name: str
    version: int
    """The latest version."""
    map_id: str
    """The latest version's map_id."""
    snapshot: int
    """The newest version whose grid is stored (``grid:<map_id>``); 0 when none is."""


@dataclasses.dataclass(frozen=True, slots=True)
class StoreStatus:
    """What ``/readyz`` says about the store."""

    available: bool
    since_s: float
    """Seconds since the store last became available or unavailable."""
    error: str | None
    """Why it is unavailable (the last failure), or ``None``."""
    durable: bool
    """The server said ``appendonly yes`` and ``appendfsync always`` when last asked."""
    durability: str
    """What the server said (``appendonly yes, appendfsync always``), or why unknown."""

    def details(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "available": self.available,
            "since_s": round(self.since_s, 3),
            "durable": self.durable,
            "durability": self.durability,
        }
        if self.error is not None:
            out["error"] = self.error
        return out


def _connection_kwargs(settings: StoreSettings) -> tuple[str, dict[str, Any]]:
    """The URL and redis-py options of ``settings``; a password given twice is an error."""
    assert settings.url is not None
    url = settings.url.get_secret_value()
    parsed = urlparse(url)
    if parsed.scheme not in ("redis", "rediss"):
        raise ValueError(
            f"CPGM_STORE_URL must start with redis:// or rediss://, not {parsed.scheme}://"
        )
    options: dict[str, Any] = {
        "socket_connect_timeout": settings.connect_timeout_s,
        "socket_timeout": settings.timeout_s,
        "socket_keepalive": True,
        # One more try on a fresh connection, for a pooled one that a Redis
        # restart closed; never a backoff, never a retry of a timeout.
        "retry": Retry(NoBackoff(), 1, supported_errors=(RedisConnectionError,)),
        "client_name": "cpgm",
    }
    if settings.password is not None:
        if parsed.password:
            raise ValueError("the Redis password is in CPGM_STORE_URL and CPGM_STORE_PASSWORD")
        options["password"] = settings.password.get_secret_value()
    if settings.username is not None:
        if parsed.username:
            raise ValueError("the Redis user is in CPGM_STORE_URL and CPGM_STORE_USERNAME")
        options["username"] = settings.username
    if parsed.scheme == "rediss":
        options["ssl_cert_reqs"] = ssl.CERT_REQUIRED
        options["ssl_check_hostname"] = True
        if settings.tls_ca_file is not None:
            options["ssl_ca_certs"] = str(settings.tls_ca_file)
    elif settings.tls_ca_file is not None:
        raise ValueError("CPGM_STORE_TLS_CA_FILE is set but CPGM_STORE_URL is not rediss://")
    return url, options


def redacted(url: str) -> str:
    """``url`` without its password, for logs and ``/readyz``.

    >>> redacted("redis://robot:s3cret@10.0.0.5:6379/0")
    'redis://robot:***@10.0.0.5:6379/0'
    """
    parsed = urlparse(url)
    if parsed.password is None:
        return url
    netloc = parsed.netloc.rsplit("@", 1)[1]
    user = parsed.username or ""
    return parsed._replace(netloc=f"{user}:***@{netloc}").geturl()


class SharedStore:
    """The Redis store of one service process (:func:`open_store` starts it).

    Synchronous methods, for worker threads: each waits for the store's event
    loop with a bound and raises :class:`StoreUnavailable` past it. The same
    operations exist as coroutines (``a``-prefixed) for code on that loop.
    """

    def __init__(
        self,
        settings: StoreSettings,
        *,
        max_cells: int,
        metrics: ServiceMetrics | None = None,
    ) -> None:
        url, options = _connection_kwargs(settings)
        self.settings = settings
        self.url = redacted(url)
        self.max_cells = max_cells
        self.metrics = metrics
        self._url = url
        self._options = options
        self._prefix = settings.prefix
        self._grid_bound = grid_bound(max_cells)
        self._available = False
        self._changed_at = time.monotonic()
        self._error: str | None = "not connected yet"
        self._durable = False
        self._durability = "not asked yet"
        self._listeners: list[Callable[[bool], None]] = []
        self._lock = threading.Lock()
        self._loop = asyncio.new_event_loop()
        self._thread = threading.Thread(target=self._run_loop, name="cpgm-store", daemon=True)
        self._redis: aioredis.Redis | None = None
        self._follow_redis: aioredis.Redis | None = None
        self._append_script: Any = None
        self._snapshot_script: Any = None
        self._monitor: asyncio.Task[None] | None = None
        self._closed = False
        self._asked = False

    # ------------------------------------------------------------ life cycle
    def start(self, wait_s: float | None = None) -> None:
        """Start the loop, the clients and the health monitor.

        With ``wait_s``, wait up to that long for the first ping's outcome (Redis
        may be away: the monitor keeps trying, and :attr:`available` says so).
        """
        self._thread.start()
        asyncio.run_coroutine_threadsafe(self._open(), self._loop).result(10)
        if wait_s is not None:
            deadline = time.monotonic() + wait_s
            while not self._asked and time.monotonic() < deadline:
                time.sleep(0.01)

    def close(self) -> None:
        """Stop the monitor and close every connection; idempotent."""
        if self._closed:
            return
        self._closed = True
        if self._thread.is_alive():
            with contextlib.suppress(Exception):
                asyncio.run_coroutine_threadsafe(self._close(), self._loop).result(_CLOSE_S)
            self._loop.call_soon_threadsafe(self._loop.stop)
            self._thread.join(_CLOSE_S)
        elif not self._loop.is_closed():
            self._loop.close()

    def __enter__(self) -> SharedStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _run_loop(self) -> None:
        asyncio.set_event_loop(self._loop)
        try:
            self._loop.run_forever()
        finally:
            # Whatever is still pending (a follower's round) ends here, on this thread.
            pending = asyncio.all_tasks(self._loop)
            for task in pending:
                task.cancel()
            self._loop.run_until_complete(asyncio.gather(*pending, return_exceptions=True))
            self._loop.run_until_complete(self._loop.shutdown_asyncgens())
            self._loop.close()

    async def _open(self) -> None:
        self._redis = aioredis.Redis.from_url(self._url, **self._options)
        follow_options = dict(self._options)
        # A blocking XREAD waits up to follow_block_ms for its answer.
        follow_options["socket_timeout"] = (
            self.settings.follow_block_ms / 1000 + self.settings.timeout_s
        )
        follow_options["client_name"] = "cpgm-follow"
        self._follow_redis = aioredis.Redis.from_url(self._url, **follow_options)
        self._append_script = self._redis.register_script(_APPEND)
        self._snapshot_script = self._redis.register_script(_SNAPSHOT)
        self._monitor = self._loop.create_task(self._watch())

    async def _close(self) -> None:
        if self._monitor is not None:
            self._monitor.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._monitor
        for client in (self._redis, self._follow_redis):
            if client is not None:
                with contextlib.suppress(Exception):
                    async with asyncio.timeout(_CLOSE_S / 2):
                        await client.aclose()

    # ---------------------------------------------------------- availability
    @property
    def available(self) -> bool:
        return self._available

    @property
    def asked(self) -> bool:
        """Redis has been pinged at least once (so :attr:`available` is an answer)."""
        return self._asked

    def status(self) -> StoreStatus:
        with self._lock:
            return StoreStatus(
                available=self._available,
                since_s=time.monotonic() - self._changed_at,
                error=None if self._available else self._error,
                durable=self._durable,
                durability=self._durability,
            )

    def on_change(self, listener: Callable[[bool], None]) -> None:
        """Call ``listener(available)`` on the store's loop each time availability flips."""
        self._listeners.append(listener)

    def _mark(self, available: bool, error: str | None = None) -> None:
        with self._lock:
            if available == self._available:
                if error is not None:
                    self._error = error
                return
            self._available = available
            self._changed_at = time.monotonic()
            self._error = error
        if self.metrics is not None:
            self.metrics.store_available.set(1 if available else 0)
        if available:
            log.info("store: Redis answers", extra={"store": self.url})
        else:
            log.warning("store: Redis unavailable", extra={"store": self.url, "error": error})
        for listener in self._listeners:
            try:
                listener(available)
            except Exception:
                log.exception("store: availability listener failed")

    async def _watch(self) -> None:
        """Ping while available (to notice a loss), and while not (to notice the return)."""
        while True:
            try:
                await self._ping()
            except asyncio.CancelledError:
                raise
            except Exception as exc:
                self._mark(False, _describe(exc))
            self._asked = True
            await asyncio.sleep(self.settings.health_interval_s)

    async def _ping(self) -> None:
        client = self._client()
        async with asyncio.timeout(self.settings.connect_timeout_s + self.settings.timeout_s):
            await client.ping()
            if not self._available:
                await self._ask_durability(client)
        self._mark(True)

    async def _ask_durability(self, client: aioredis.Redis) -> None:
        try:
            config = await client.config_get("append*")
        except (ResponseError, NoPermissionError) as exc:
            durable, said = False, f"unknown: CONFIG GET refused ({exc})"
        else:
            appendonly = str(_text(config.get("appendonly", b"?")))
            appendfsync = str(_text(config.get("appendfsync", b"?")))
            durable = appendonly == "yes" and appendfsync == "always"
            said = f"appendonly {appendonly}, appendfsync {appendfsync}"
        if not durable:
            log.warning(
                "store: acknowledged writes may be lost if Redis crashes",
                extra={"store": self.url, "durability": said},
            )
        with self._lock:
            self._durable, self._durability = durable, said

    def _client(self) -> aioredis.Redis:
        if self._redis is None:
            raise StoreUnavailable("the store is not started", self.settings.retry_after_s)
        return self._redis

    # ------------------------------------------------------------- plumbing
    async def _op(self, op: str, work: Callable[[aioredis.Redis], Awaitable[T]]) -> T:
        """Run one store operation with its bounds, metrics and failure mapping."""
        if not self._available:
            self._count(op, "unavailable")
            raise StoreUnavailable(
                f"the shared store is unavailable ({self._error})", self.settings.retry_after_s
            )
        client = self._client()
        started = time.perf_counter()
        bound = self.settings.connect_timeout_s + 2 * self.settings.timeout_s
        try:
            async with asyncio.timeout(bound):
                result = await work(client)
        except (StoreCorrupt, AppendConflict) as exc:
            self._count(op, "corrupt" if isinstance(exc, StoreCorrupt) else "conflict")
            raise
        except (
            RedisConnectionError,
            RedisTimeoutError,
            TimeoutError,
            OSError,
            ReadOnlyError,
        ) as exc:
            self._count(op, "unavailable")
            reason = _describe(exc)
            self._mark(False, reason)
            raise StoreUnavailable(
                f"the shared store did not answer: {reason}", self.settings.retry_after_s
            ) from None
        except NoPermissionError as exc:
            self._count(op, "unavailable")
            raise StoreUnavailable(
                f"the shared store refused the command: {exc}", self.settings.retry_after_s
            ) from None
        except ResponseError as exc:
            if _refused(exc):  # an ACL that lacks a command, met inside a script
                self._count(op, "unavailable")
                raise StoreUnavailable(
                    f"the shared store refused the command: {exc}", self.settings.retry_after_s
                ) from None
            self._count(op, "corrupt")
            raise StoreCorrupt(f"Redis refused {op}: {exc}", op) from None
        self._count(op, "ok")
        if self.metrics is not None:
            self.metrics.store_seconds.labels(op).observe(time.perf_counter() - started)
        return result

    def _count(self, op: str, outcome: str) -> None:
        if self.metrics is not None:
            self.metrics.store_requests.labels(op, outcome).inc()

    def _call(self, coroutine: Coroutine[Any, Any, T], bound_s: float | None = None) -> T:
        """Run ``coroutine`` on the store's loop from another thread, within a bound."""
        if self._closed:
            coroutine.close()
            raise StoreUnavailable("the shared store is closed", self.settings.retry_after_s)
        if bound_s is None:
            bound_s = self.settings.connect_timeout_s + 2 * self.settings.timeout_s
        future = asyncio.run_coroutine_threadsafe(coroutine, self._loop)
        try:
            return future.result(bound_s + _CALL_MARGIN_S)
        except FutureTimeout:
            future.cancel()
            raise StoreUnavailable(
                "the shared store did not answer in time", self.settings.retry_after_s
            ) from None

    def _key(self, *parts: str) -> str:
        return self._prefix + ":".join(parts)

    # ----------------------------------------------------------------- grids
    async def aput_grid(self, map_id: str, blob: bytes) -> None:
        """Store ``blob`` (``encode_grid`` bytes) under ``map_id``; idempotent."""
        _check_map_id(map_id)
        key = self._key("grid", map_id)

        async def put(client: aioredis.Redis) -> None:
            await client.set(key, blob)

        await self._op("put_grid", put)

    async def aget_grid(self, map_id: str) -> bytes | None:
        """The stored bytes of ``map_id`` (unverified: see :meth:`load_map`), or ``None``."""
        _check_map_id(map_id)
        key = self._key("grid", map_id)
        bound = self._grid_bound

        async def get(client: aioredis.Redis) -> bytes | None:
            async with client.pipeline(transaction=False) as pipe:
                pipe.exists(key)
                pipe.getrange(key, 0, bound)
                exists, value = await pipe.execute()
            if not exists:
                return None
            data = bytes(value)
            if len(data) > bound:
                raise StoreCorrupt(
                    f"stored grid is longer than any map of CPGM_MAX_CELLS={self.max_cells} "
                    f"cells ({bound} bytes)",
                    key,
                )
            return data

        blob = await self._op("get_grid", get)
        if self.metrics is not None:
            self.metrics.store_lookups.labels("miss" if blob is None else "hit").inc()
        return blob

    def decode(self, blob: bytes, map_id: str) -> cpgm.OccupancyMap:
        """``blob`` as the map ``map_id``; :class:`StoreCorrupt` when it is not that map."""
        try:
            return cpgm.decode_grid(blob, max_cells=self.max_cells, map_id=map_id)
        except InvalidInput as exc:
            self._count("load_map", "corrupt")
            log.error(
                "store: refused a stored grid",
                extra={"map_id": map_id, "reason": exc.message, "details": exc.details},
            )
            raise StoreCorrupt(
                f"the stored grid of {map_id} was refused: {exc.message}",
                self._key("grid", map_id),
            ) from None

    # ------------------------------------------------------------ named maps
    async def aappend(
        self, name: str, version: int, record: bytes, map_id: str, *, grid_stored: bool
    ) -> None:
        """Append ``record`` as ``version`` of ``name``; :class:`AppendConflict` unless next.

        Returns once Redis has acknowledged it (with ``appendfsync always``, once
        it is in the AOF on disk).
        """
        _check_name(name)
        _check_map_id(map_id)
        if version < 1:
            raise ValueError(f"versions start at 1, not {version}")
        if len(record) > self.settings.max_record_bytes:
            raise ValueError(f"record of {len(record)} bytes is over CPGM_STORE_MAX_RECORD_BYTES")
        keys = [
            self._key("name", name),
            self._key("log", name),
            self._key("names"),
            self._key("where", map_id),
            self._key("grids", name),
        ]
        args: list[Any] = [
            name,
            version,
            record,
            map_id,
            1 if grid_stored else 0,
            self.settings.log_keep,
        ]
        script = self._append_script

        async def append(client: aioredis.Redis) -> None:
            done, latest = await script(keys=keys, args=args, client=client)
            if not int(done):
                raise AppendConflict(name, version, int(latest))

        await self._op("append", append)

    async def ahead(self, name: str) -> Head | None:
        """The latest version of ``name``, its map_id and newest stored grid; ``None``: unknown."""
        _check_name(name)
        key = self._key("name", name)

        async def head(client: aioredis.Redis) -> Head | None:
            fields = await client.hmget(key, ["version", "map_id", "snapshot"])
            if fields[0] is None:
                return None
            version = _parse_version(fields[0], key)
            map_id = _text(fields[1]) if fields[1] is not None else ""
            if not _MAP_ID.fullmatch(map_id):
                raise StoreCorrupt("name hash has no valid map_id", key)
            snapshot = _parse_version(fields[2], key) if fields[2] is not None else 0
            if snapshot > version:
                raise StoreCorrupt("name hash has a stored grid newer than its latest", key)
            return Head(name, version, map_id, snapshot)

        return await self._op("head", head)

    async def alatest(self, name: str) -> int:
        """The latest version of ``name``; 0 for an unknown name."""
        head = await self.ahead(name)
        return 0 if head is None else head.version

    async def arecords(self, name: str, after: int = 0, limit: int = _READ_COUNT) -> list[Record]:
        """Up to ``limit`` records of ``name`` after version ``after``, in version order."""
        _check_name(name)
        key = self._key("log", name)

        async def read(client: aioredis.Redis) -> list[Record]:
            entries: Any = await client.xrange(key, min=f"({after}-0", max="+", count=limit)
            return [self._record(name, key, entry) for entry in entries]

        return await self._op("records", read)

    async def anames(self) -> list[str]:
        """Every name in the store, sorted."""
        key = self._key("names")

        async def read(client: aioredis.Redis) -> list[str]:
            members = await client.smembers(key)
            names = sorted(_text(member) for member in members)
            for name in names:
                if not NAME.fullmatch(name):
                    raise StoreCorrupt(f"{name[:80]!r} is not a map name", key)
            return names

        return await self._op("names", read)

    async def alocate(self, map_id: str) -> tuple[str, int] | None:
        """``(name, version)`` whose grid is ``map_id`` (the last one written), or ``None``."""
        _check_map_id(map_id)
        key = self._key("where", map_id)

        async def read(client: aioredis.Redis) -> tuple[str, int] | None:
            value = await client.get(key)
            if value is None:
                return None
            name, _, version = _text(value).partition(" ")
            if not NAME.fullmatch(name):
                raise StoreCorrupt("map index names no valid map name", key)
            return name, _parse_version(version.encode(), key)

        return await self._op("locate", read)

    async def aput_snapshot(self, name: str, version: int, map_id: str, blob: bytes) -> None:
        """Store the grid of version ``version`` of ``name`` (already appended) as a snapshot."""
        _check_name(name)
        await self.aput_grid(map_id, blob)
        keys = [self._key("name", name), self._key("grids", name)]
        script = self._snapshot_script

        async def mark(client: aioredis.Redis) -> None:
            done = await script(keys=keys, args=[version], client=client)
            if not int(done):
                raise ValueError(f"version {version} of {name!r} is not appended")

        await self._op("put_snapshot", mark)

    async def astored(self, name: str) -> list[int]:
        """The versions of ``name`` whose grid is stored, in order."""
        _check_name(name)
        key = self._key("grids", name)

        async def read(client: aioredis.Redis) -> list[int]:
            members: Any = await client.zrange(key, 0, -1)
            return sorted(_parse_version(member, key) for member in members)

        return await self._op("stored", read)

    async def afollow(self, positions: dict[str, int], block_ms: int | None = None) -> list[Record]:
        """Records after ``positions`` (name -> last version held), waiting up to ``block_ms``.

        One ``XREAD BLOCK`` round on a connection of its own: returns as soon as
        any name has a new record, or ``[]`` when none came in the time.
        """
        if not positions:
            return []
        for name in positions:
            _check_name(name)
        block = self.settings.follow_block_ms if block_ms is None else block_ms
        streams: dict[Any, Any] = {
            self._key("log", name): f"{version}-0" for name, version in positions.items()
        }
        by_key = {self._key("log", name): name for name in positions}
        follower = self._follow_redis
        assert follower is not None

        async def read(_client: aioredis.Redis) -> list[Record]:
            reply: Any = await follower.xread(streams, count=_READ_COUNT, block=block)
            records: list[Record] = []
            for stream_key, entries in reply or []:
                key = _text(stream_key)
                name = by_key.get(key)
                if name is None:
                    raise StoreCorrupt("XREAD answered a stream it was not asked", key)
                records.extend(self._record(name, key, entry) for entry in entries)
            return records

        return await self._op("follow", read)

    def _record(self, name: str, key: str, entry: Any) -> Record:
        entry_id, fields = entry
        match = _ENTRY_ID.fullmatch(entry_id if isinstance(entry_id, bytes) else bytes(entry_id))
        if match is None:
            raise StoreCorrupt(f"log entry id {entry_id!r:.40} is not <version>-0", key)
        data = fields.get(b"record") if isinstance(fields, dict) else None
        if not isinstance(data, bytes) or len(fields) != 1:
            raise StoreCorrupt("log entry is not one 'record' field", key)
        if len(data) > self.settings.max_record_bytes:
            raise StoreCorrupt(
                f"log record of {len(data)} bytes is over CPGM_STORE_MAX_RECORD_BYTES", key
            )
        return Record(name, int(match.group(1)), data)

    # ------------------------------------------------- the synchronous facade
    def put_grid(self, map_id: str, blob: bytes) -> None:
        self._call(self.aput_grid(map_id, blob))

    def get_grid(self, map_id: str) -> bytes | None:
        return self._call(self.aget_grid(map_id))

    def load_map(self, map_id: str) -> cpgm.OccupancyMap | None:
        """The map ``map_id`` from the store, verified, or ``None``; the check (decompressing,
        hashing: CPU work) runs on the calling thread, not on the store's loop."""
        blob = self.get_grid(map_id)
        if blob is None:
            return None
        started = time.perf_counter()
        occupancy = self.decode(blob, map_id)
        if self.metrics is not None:
            self.metrics.store_seconds.labels("decode_grid").observe(time.perf_counter() - started)
        return occupancy

    def append(
        self, name: str, version: int, record: bytes, map_id: str, *, grid_stored: bool
    ) -> None:
        self._call(self.aappend(name, version, record, map_id, grid_stored=grid_stored))

    def head(self, name: str) -> Head | None:
        return self._call(self.ahead(name))

    def latest(self, name: str) -> int:
        return self._call(self.alatest(name))

    def records(self, name: str, after: int = 0, limit: int = _READ_COUNT) -> list[Record]:
        return self._call(self.arecords(name, after, limit))

    def names(self) -> list[str]:
        return self._call(self.anames())

    def locate(self, map_id: str) -> tuple[str, int] | None:
        return self._call(self.alocate(map_id))

    def put_snapshot(self, name: str, version: int, map_id: str, blob: bytes) -> None:
        self._call(self.aput_snapshot(name, version, map_id, blob))

    def stored(self, name: str) -> list[int]:
        return self._call(self.astored(name))

    def follow(self, positions: dict[str, int], block_ms: int | None = None) -> list[Record]:
        block = self.settings.follow_block_ms if block_ms is None else block_ms
        return self._call(
            self.afollow(positions, block),
            block / 1000 + self.settings.connect_timeout_s + 2 * self.settings.timeout_s,
        )

    def run(self, coroutine: Coroutine[Any, Any, T], bound_s: float) -> T:
        """Run ``coroutine`` on the store's loop and wait for it at most ``bound_s``."""
        return self._call(coroutine, bound_s)

    def submit(self, coroutine: Coroutine[Any, Any, T]) -> concurrent.futures.Future[T]:
        """Start ``coroutine`` on the store's loop (a follower); cancel the future to stop it."""
        return asyncio.run_coroutine_threadsafe(coroutine, self._loop)


def open_store(
    settings: StoreSettings, *, max_cells: int, metrics: ServiceMetrics | None = None
) -> SharedStore | None:
    """The started store of ``settings``, or ``None`` when no URL is set."""
    if settings.url is None:
        return None
    store = SharedStore(settings, max_cells=max_cells, metrics=metrics)
    store.start(wait_s=settings.connect_timeout_s + settings.timeout_s)
    return store


def grid_bound(max_cells: int) -> int:
    """Most bytes :func:`cpgm.encode_grid` writes for a map of at most ``max_cells`` cells.

    The magic (13 bytes), the header (41) and zlib's worst case: incompressible
    cells take 5 bytes more per 16 KiB block, and 6 more for the stream.

    >>> grid_bound(16_384)
    16454
    """
    return 13 + 41 + max_cells + 5 * (max_cells // 16_384 + 1) + 6


def _check_name(name: str) -> None:
    if not NAME.fullmatch(name):
        raise ValueError(f"{name[:80]!r} is not a map name ([A-Za-z0-9._-]{{1,64}})")


def _check_map_id(map_id: str) -> None:
    if not _MAP_ID.fullmatch(map_id):
        raise ValueError(f"{map_id[:80]!r} is not a map_id (64 hex digits)")


def _parse_version(value: bytes | str, key: str) -> int:
    text = _text(value)
    if not text.isdigit() or len(text) > 18 or int(text) < 1:
        raise StoreCorrupt(f"{text[:40]!r} is not a version", key)
    return int(text)


def _text(value: bytes | str | Any) -> str:
    if isinstance(value, bytes):
        return value.decode("utf-8", errors="replace")
    return str(value)


def _refused(exc: ResponseError) -> bool:
    text = str(exc)
    return text.startswith("NOPERM") or "can't run this command" in text


def _describe(exc: BaseException) -> str:
    text = str(exc) or type(exc).__name__
    return text[:200]


def record_fields(data: bytes) -> dict[str, Any]:
    """The fields of a record this service reads itself (the rest is passed on as is)."""
    try:
        value = json.loads(data)
    except ValueError:
        return {}
    return value if isinstance(value, dict) else {}
