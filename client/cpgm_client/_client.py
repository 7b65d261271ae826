"""``Client`` and ``AsyncClient``: the operations of :class:`~cpgm_client._core.Core`, driven.

An operation is an exchange (a generator of steps, see :mod:`cpgm_client._protocol`).
:func:`_drive` performs its steps with blocking calls, :func:`_drive_async` with
awaits; :func:`_blocking` and :func:`_awaiting` make a client method of an
operation, so each method is written once, with its signature and docstring.
"""

from __future__ import annotations

import asyncio
import functools
import inspect
import re
import time
from collections.abc import Callable, Coroutine, Sequence
from types import TracebackType
from typing import (
    TYPE_CHECKING,
    Any,
    ClassVar,
    Concatenate,
    Generic,
    ParamSpec,
    Self,
    TypeVar,
    Unpack,
)

from cpgm_client._core import ClientOptions, Core
from cpgm_client._errors import TransportError
from cpgm_client._protocol import Exchange, Outcome, Sleep
from cpgm_client._transports import (
    AsyncHttpTransport,
    AsyncTransport,
    AsyncZenohTransport,
    HttpTransport,
    SyncTransport,
    ZenohTransport,
)

if TYPE_CHECKING:
    import zenoh

__all__ = ["AsyncClient", "Client"]

P = ParamSpec("P")
T = TypeVar("T")
TransportT = TypeVar("TransportT", SyncTransport, AsyncTransport)


def _drive(transport: SyncTransport, steps: Exchange[T]) -> T:
    outcome: Outcome = None
    try:
        while True:
            step = steps.send(outcome)
            if isinstance(step, Sleep):
                time.sleep(step.seconds)
                outcome = None
                continue
            try:
                outcome = transport.send(step.request, step.timeout_s)
            except TransportError as exc:
                outcome = exc
    except StopIteration as done:
        result: T = done.value
        return result


async def _drive_async(transport: AsyncTransport, steps: Exchange[T]) -> T:
    outcome: Outcome = None
    try:
        while True:
            step = steps.send(outcome)
            if isinstance(step, Sleep):
                await asyncio.sleep(step.seconds)
                outcome = None
                continue
            try:
                outcome = await transport.send(step.request, step.timeout_s)
            except TransportError as exc:
                outcome = exc
    except StopIteration as done:
        result: T = done.value
        return result


def _blocking(
    operation: Callable[Concatenate[Core, P], Exchange[T]],
) -> Callable[Concatenate[Client, P], T]:
    def method(self: Client, /, *args: P.args, **kwargs: P.kwargs) -> T:
        return _drive(self.transport, operation(self._core, *args, **kwargs))

    return _documented(method, operation, "{}")


def _awaiting(
    operation: Callable[Concatenate[Core, P], Exchange[T]],
) -> Callable[Concatenate[AsyncClient, P], Coroutine[Any, Any, T]]:
    async def method(self: AsyncClient, /, *args: P.args, **kwargs: P.kwargs) -> T:
        return await _drive_async(self.transport, operation(self._core, *args, **kwargs))

    return _documented(method, operation, "Coroutine[Any, Any, {}]")


M = TypeVar("M", bound=Callable[..., Any])


def _documented(method: M, operation: Callable[..., Any], returns: str) -> M:
    """``method`` with the name, docstring and parameters of ``operation``.

    Its return annotation is what the method returns, not the exchange.
    """
    functools.update_wrapper(method, operation)
    del method.__wrapped__  # type: ignore[attr-defined]
    signature = inspect.signature(operation)
    result = re.sub(r"^Exchange\[(.*)\]$", r"\1", str(signature.return_annotation))
    method.__signature__ = signature.replace(  # type: ignore[attr-defined]
        return_annotation=returns.format(result)
    )
    return method


class _Base(Generic[TransportT]):
    """The options, the transport and the maps a client remembers."""

    # The transports a subclass is built on, blocking or async.
    _http_transport: ClassVar[type[HttpTransport | AsyncHttpTransport]]
    _zenoh_transport: ClassVar[type[ZenohTransport | AsyncZenohTransport]]

    def __init__(self, transport: TransportT, **options: Unpack[ClientOptions]) -> None:
        self.transport: TransportT = transport
        self._core = Core(transport.endpoints, **options)

    @classmethod
    def http(cls, url: str | Sequence[str], **options: Unpack[ClientOptions]) -> Self:
        """A client of the service at ``url`` (a base URL, or several tried in turn).

        For TLS, proxies or connection limits, build the transport with an
        ``httpx`` client of your own: ``Client(HttpTransport(url, http=...))``.
        """
        transport: Any = cls._http_transport(url)
        return cls(transport, **options)

    @classmethod
    def zenoh(
        cls,
        connect: str | Sequence[str] = (),
        *,
        prefix: str = "cpgm",
        config: zenoh.Config | None = None,
        session: zenoh.Session | None = None,
        **options: Unpack[ClientOptions],
    ) -> Self:
        """A client over zenoh: a session to ``connect`` (the service's peer, or a router).

        ``config`` replaces that session's configuration (TLS, ACL...); a
        ``session`` of your own is used as it is, and left open by ``close``.
        """
        transport: Any
        if session is not None:
            transport = cls._zenoh_transport(session, prefix)
        else:
            transport = cls._zenoh_transport.open(connect, prefix=prefix, config=config)
        return cls(transport, **options)


class Client(_Base[SyncTransport]):
    """A blocking client of the CPGM planning service, over HTTP or zenoh.

    Build it with :meth:`http` or :meth:`zenoh`, or around any
    :class:`SyncTransport`; close it (or use ``with``) to close its connections.

    Options (keywords of every constructor): ``api_key``; ``timeout_s``, the
    deadline of each call [s] (30); ``retries`` after ``OVERLOADED`` or a
    transport failure (3, or a :class:`Retry`); ``remember_maps``, how many maps
    it keeps to send by ``map_id`` and again on ``MAP_NOT_FOUND`` (8).
    """

    plan = _blocking(Core.plan)
    plan_batch = _blocking(Core.plan_batch)
    upload_map = _blocking(Core.upload_map)
    map_info = _blocking(Core.map_info)
    list_maps = _blocking(Core.list_maps)
    update_map = _blocking(Core.update_map)
    validate_path = _blocking(Core.validate_path)
    _http_transport = HttpTransport
    _zenoh_transport = ZenohTransport

    def close(self) -> None:
        self.transport.close()

    def __enter__(self) -> Self:
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        value: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        self.close()


class AsyncClient(_Base[AsyncTransport]):
    """:class:`Client` for asyncio: the same methods, awaited.

    Close it with ``await client.aclose()``, or use ``async with``.
    """

    plan = _awaiting(Core.plan)
    plan_batch = _awaiting(Core.plan_batch)
    upload_map = _awaiting(Core.upload_map)
    map_info = _awaiting(Core.map_info)
    list_maps = _awaiting(Core.list_maps)
    update_map = _awaiting(Core.update_map)
    validate_path = _awaiting(Core.validate_path)
    _http_transport = AsyncHttpTransport
    _zenoh_transport = AsyncZenohTransport

    async def aclose(self) -> None:
        await self.transport.aclose()

    async def __aenter__(self) -> Self:
        return self

    async def __aexit__(
        self,
        kind: type[BaseException] | None,
        value: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        await self.aclose()
