"""The conversation with the service, without I/O: what to send, and what an answer means.

One call to the service is an *exchange*: a generator that yields
:class:`Send` (send this request, wait at most this long) and :class:`Sleep`
(wait before trying again), is sent back each step's outcome (an
:class:`Answer`, or the :class:`~cpgm_client.TransportError` the transport
raised), and returns the answer's JSON. Retries after ``OVERLOADED`` and
transport failures, the map sent again on ``MAP_NOT_FOUND`` and the deadline
all live here, once; :class:`~cpgm_client.Client` drives exchanges with
blocking calls and :class:`~cpgm_client.AsyncClient` with awaits.

A hand-driven exchange, as a client would drive it:

>>> request = Request("map_info", map_id="ab" * 32, request_id="r1")
>>> steps = exchange(request, Retry(retries=1), deadline=10.0, clock=lambda: 0.0)
>>> first = next(steps)
>>> first.timeout_s
10.0
>>> overloaded = b'{"error": {"code": "OVERLOADED", "message": "busy", "details": {}}}'
>>> steps.send(Answer(503, overloaded, retry_after_s=1.0)).seconds >= 1.0
True
>>> type(steps.send(None)).__name__
'Send'
>>> try:
...     steps.send(Answer(200, b'{"map_id": "ab"}'))
... except StopIteration as done:
...     print(done.value)
{'map_id': 'ab'}
"""

from __future__ import annotations

import email.utils
import json
import logging
import random
import re
import time
from collections.abc import Callable, Generator, Mapping
from dataclasses import dataclass, replace
from typing import Any, Literal, TypeAlias, TypeVar

from cpgm_client._errors import (
    CpgmClientError,
    DeadlineExceeded,
    MapNotFound,
    Overloaded,
    ProtocolError,
    TransportError,
    error_from_wire,
)

__all__ = [
    "Answer",
    "Exchange",
    "Outcome",
    "Request",
    "Retry",
    "Route",
    "Send",
    "Sleep",
    "Step",
    "exchange",
    "http_headers",
    "http_target",
    "parse_retry_after",
    "read_answer",
    "zenoh_attachment",
    "zenoh_error_answer",
    "zenoh_key",
]

log = logging.getLogger("cpgm_client")

T = TypeVar("T")
Json: TypeAlias = dict[str, Any]
Route: TypeAlias = Literal[
    "plan", "plan_batch", "path_validate", "maps", "maps_list", "map_info", "map_update"
]

_GATEWAY_STATUSES = frozenset({502, 503, 504})
"""A proxy's own failures: another attempt (or another replica behind it) may succeed."""


@dataclass(frozen=True, slots=True)
class Request:
    """One request: its route, JSON body, path parameter (a map id or name), API key and id."""

    route: Route
    body: Json | None = None
    map_id: str | None = None
    """The route's path parameter: ``map_info``'s map id or name, ``map_update``'s name."""
    request_id: str = ""
    api_key: str | None = None

    def payload(self) -> bytes | None:
        if self.body is None:
            return None
        return json.dumps(self.body, separators=(",", ":"), allow_nan=False).encode()

    def inline(self, map_wire: Json) -> Request:
        """This request with the map itself in place of its ``map_id``."""
        body = {key: value for key, value in (self.body or {}).items() if key != "map_id"}
        return replace(self, body={"map": map_wire, **body})


@dataclass(frozen=True, slots=True)
class Answer:
    """What came back: a status (zenoh: 200, or the error body's ``status``) and the body."""

    status: int
    body: bytes
    retry_after_s: float | None = None
    """HTTP ``Retry-After``, in seconds."""


@dataclass(frozen=True, slots=True)
class Send:
    """Step: send ``request`` and wait at most ``timeout_s`` for its answer."""

    request: Request
    timeout_s: float


@dataclass(frozen=True, slots=True)
class Sleep:
    """Step: wait ``seconds`` before the next attempt."""

    seconds: float


Step: TypeAlias = Send | Sleep
Outcome: TypeAlias = Answer | TransportError | None
"""What a driver sends back: a :class:`Send`'s answer or failure, ``None`` after a Sleep."""
Exchange: TypeAlias = Generator[Step, Outcome, T]


@dataclass(frozen=True, slots=True)
class Retry:
    """How many times a call is tried again, and how long it waits in between.

    Parameters
    ----------
    retries : int
        Attempts after the first, for ``OVERLOADED`` and transport failures
        together (the map sent again on ``MAP_NOT_FOUND`` is not counted).
    backoff_s : float
        First wait after a transport failure [s]; it doubles each round, up to
        ``max_backoff_s``, with jitter. ``OVERLOADED`` waits its ``Retry-After``.
    max_backoff_s : float
        Longest wait after a transport failure [s].
    """

    retries: int = 3
    backoff_s: float = 0.1
    max_backoff_s: float = 2.0

    def delay(self, retry: int, failure: CpgmClientError, endpoints: int, jitter: float) -> float:
        """The wait before retry number ``retry`` (from 1), ``jitter`` drawn from ``[0, 1)``.

        Examples
        --------
        >>> Retry().delay(1, Overloaded("OVERLOADED", "busy", status=503,
        ...                             details={"retry_after_s": 1}), 1, jitter=0.0)
        1.0
        >>> from cpgm_client._errors import Unreachable
        >>> [Retry(backoff_s=0.1).delay(n, Unreachable(), 2, jitter=1.0) for n in (1, 2, 3, 4)]
        [0.0, 0.1, 0.0, 0.2]
        """
        if isinstance(failure, Overloaded) and failure.retry_after_s is not None:
            # Never earlier than the service asked; spread a fleet's retries a little.
            return failure.retry_after_s * (1.0 + 0.1 * jitter)
        if retry % endpoints:
            return 0.0  # a failover: the next endpoint has not been tried in this round
        rounds = retry // endpoints
        wait = min(self.max_backoff_s, self.backoff_s * 2.0 ** (rounds - 1))
        return wait * (0.5 + 0.5 * jitter)


def _read(outcome: Outcome, request: Request) -> Json | CpgmClientError:
    """The answer's JSON, or the failure a retry may cure; raises any other failure."""
    if isinstance(outcome, TransportError):
        return outcome
    if not isinstance(outcome, Answer):
        raise TypeError(f"a Send step needs an Answer or a TransportError, not {outcome!r}")
    try:
        return read_answer(outcome, request.request_id)
    except Overloaded as exc:
        return exc
    except ProtocolError as exc:
        if exc.status not in _GATEWAY_STATUSES:
            raise
        return exc


def exchange(
    request: Request,
    policy: Retry,
    deadline: float,
    *,
    endpoints: int = 1,
    inline_map: Json | None = None,
    clock: Callable[[], float] = time.monotonic,
    jitter: Callable[[], float] = random.random,
) -> Exchange[Json]:
    """One call: send ``request`` until it is answered, retried or out of time.

    Parameters
    ----------
    request : Request
        What to send first.
    policy : Retry
        Retries and back-off.
    deadline : float
        ``clock()`` time after which no answer is awaited any more.
    endpoints : int
        Endpoints the transport fails over between (HTTP base URLs).
    inline_map : dict, optional
        The map of a request by ``map_id``: on ``MAP_NOT_FOUND`` it is sent
        again with this map inline, once.

    Returns
    -------
    dict
        The JSON of the answer.

    Raises
    ------
    ServiceError
        The service's error, once retries are spent or for an error that no
        retry can change.
    TransportError
        No answer: :class:`DeadlineExceeded`, or the last failure once retries are spent.
    """
    retry = 0
    while True:
        remaining = deadline - clock()
        if remaining <= 0:
            raise DeadlineExceeded(f"{request.route}: no answer before the deadline")
        outcome = yield Send(request, remaining)
        if isinstance(outcome, DeadlineExceeded):
            raise outcome
        try:
            read = _read(outcome, request)
        except MapNotFound:
            if inline_map is None or "map_id" not in (request.body or {}):
                raise
            log.info("%s: the service lost map %s, sending it again", request.route,
                     (request.body or {})["map_id"])  # fmt: skip
            request, inline_map = request.inline(inline_map), None
            continue
        if not isinstance(read, CpgmClientError):
            return read
        failure = read
        if retry >= policy.retries:
            raise failure
        retry += 1
        wait = policy.delay(retry, failure, endpoints, jitter())
        if clock() + wait >= deadline:
            raise failure  # waiting would pass the deadline: this is the reason to report
        log.info("%s: %s; retry %d of %d in %.2f s", request.route, failure, retry,
                 policy.retries, wait)  # fmt: skip
        if wait > 0:
            yield Sleep(wait)


def read_answer(answer: Answer, request_id: str | None = None) -> Json:
    """The JSON of a successful answer; raise the error an unsuccessful one stands for.

    Examples
    --------
    >>> read_answer(Answer(200, b'{"map_id": "ab"}'))
    {'map_id': 'ab'}
    >>> read_answer(Answer(404, b'{"error": {"code": "MAP_NOT_FOUND", "message": "evicted"}}'))
    Traceback (most recent call last):
    ...
    cpgm_client._errors.MapNotFound: MAP_NOT_FOUND: evicted
    """
    try:
        body = json.loads(answer.body)
    except ValueError:
        body = None
    if isinstance(body, dict):
        error = body.get("error")
        if answer.status == 200 and error is None:
            return body
        if isinstance(error, Mapping) and isinstance(error.get("code"), str):
            exc = error_from_wire(error, answer.status, request_id)
            if isinstance(exc, Overloaded) and answer.retry_after_s is not None:
                exc.details.setdefault("retry_after_s", answer.retry_after_s)
            raise exc
    excerpt = answer.body[:200].decode("utf-8", "replace")
    raise ProtocolError(
        f"an answer with status {answer.status} that is not the service's JSON: {excerpt!r}",
        answer.status,
    )


# ------------------------------------------------------------------------ HTTP
OPERATIONS: dict[Route, tuple[Literal["GET", "POST"], str, str]] = {
    "plan": ("POST", "/plan", "plan"),
    "plan_batch": ("POST", "/plan/batch", "plan/batch"),
    "maps": ("POST", "/maps", "maps"),
    "maps_list": ("GET", "/maps", "maps_list"),
    "map_info": ("GET", "/maps/{name}", "maps/{name}"),
    "map_update": ("POST", "/maps/{name}/updates", "maps/{name}/updates"),
    "path_validate": ("POST", "/paths/validate", "paths/validate"),
}
"""Route -> its HTTP method, its path and its zenoh key (under the prefix), ``{...}``
for its path parameter (a map's id or name): the rows of the service's operation table
this client uses (a test checks them against it; the client does not import the
service)."""
_PARAMETER = re.compile(r"\{\w+\}")


def _filled(template: str, request: Request) -> str:
    return _PARAMETER.sub(lambda _: request.map_id or "", template)


def http_target(request: Request) -> tuple[str, str]:
    """The method and path of ``request``.

    >>> http_target(Request("plan_batch", {}))
    ('POST', '/plan/batch')
    >>> http_target(Request("map_info", map_id="ab"))
    ('GET', '/maps/ab')
    """
    method, path, _ = OPERATIONS[request.route]
    return method, _filled(path, request)


def http_headers(request: Request) -> dict[str, str]:
    headers = {"Accept": "application/json", "X-Request-ID": request.request_id}
    if request.body is not None:
        headers["Content-Type"] = "application/json"
    if request.api_key is not None:
        headers["X-API-Key"] = request.api_key
    return headers


def parse_retry_after(value: str | None, now: Callable[[], float] = time.time) -> float | None:
    """``Retry-After`` in seconds: a number of seconds, or an HTTP date (a proxy's).

    >>> parse_retry_after("1"), parse_retry_after(None), parse_retry_after("soon")
    (1.0, None, None)
    """
    if value is None:
        return None
    try:
        return max(0.0, float(value))
    except ValueError:
        pass
    try:
        when = email.utils.parsedate_to_datetime(value)
    except (TypeError, ValueError):
        return None
    return max(0.0, when.timestamp() - now())


# ----------------------------------------------------------------------- zenoh
def zenoh_key(prefix: str, request: Request) -> str:
    """The key ``request`` is a query on.

    >>> zenoh_key("cpgm/", Request("map_info", map_id="ab"))
    'cpgm/maps/ab'
    """
    _, _, key = OPERATIONS[request.route]
    return f"{prefix.rstrip('/')}/{_filled(key, request)}"


def zenoh_attachment(request: Request, timeout_s: float) -> bytes:
    """The query's attachment: API key, request id, and the time left to answer [ms].

    >>> zenoh_attachment(Request("plan", {}, request_id="r1"), 0.25)
    b'{"request_id":"r1","timeout_ms":250}'
    """
    fields: Json = {"request_id": request.request_id, "timeout_ms": max(1, round(timeout_s * 1e3))}
    if request.api_key is not None:
        fields = {"api_key": request.api_key, **fields}
    return json.dumps(fields, separators=(",", ":")).encode()


def zenoh_error_answer(payload: bytes) -> Answer | None:
    """The answer of an error reply from the service; ``None`` for zenoh's own (``Timeout``).

    >>> zenoh_error_answer(b'{"error": {"code": "NO_PATH"}, "status": 422}').status
    422
    >>> zenoh_error_answer(b"Timeout") is None
    True
    """
    try:
        body = json.loads(payload)
    except ValueError:
        return None
    status = body.get("status") if isinstance(body, dict) else None
    if not isinstance(status, int) or isinstance(status, bool):
        return None
    return Answer(status, payload)
