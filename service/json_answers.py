"""An answer's JSON bytes, its poses written by a compiled pass instead of a dict apiece.

A plan's answer holds a pose object per path cell (``{"x": .., "y": .., "yaw": ..}``),
twice with the smoothed path: built as Python dicts, then serialized, they were most
of what the service added to a 1000-pose plan (a profile of the handler: ~0.9 ms
building the dicts and their floats, ~1.1 ms serializing them). Here orjson writes the
poses' array as one ``[[x,y,yaw],...]`` list straight from its doubles (the shortest
text that reads back to the same double, as pydantic-core writes the rest of the
answer: the same bytes, and no Python float per number), and a compiled pass, without
the GIL, turns each ``[x,y,yaw]`` into ``{"x":x,"y":y,"yaw":yaw}``.

A pose list goes into an answer as a :class:`Fragment`; :func:`to_json` serializes
the answer with a placeholder for each fragment (a string carrying a random per-process
token, which no request can predict) and puts the fragments' bytes in their places, in
one pass.
"""

from __future__ import annotations

import secrets
from typing import Any

import numpy as np
import numpy.typing as npt
import orjson
import pydantic_core
from numba import njit

__all__ = ["Fragment", "cells_json", "poses_json", "to_json", "warm_up"]

_TOKEN = secrets.token_hex(16)
_PLACEHOLDER = f'"{_TOKEN}"'.encode()
_KEYS = (b'{"x":', b',"y":', b',"yaw":')
_NUMPY = orjson.OPT_SERIALIZE_NUMPY


class Fragment:
    """JSON text already written, put into an answer as it is by :func:`to_json`."""

    __slots__ = ("text",)

    def __init__(self, text: bytes) -> None:
        self.text = text


def _key(key: bytes) -> npt.NDArray[np.uint8]:
    return np.frombuffer(key, np.uint8)


_OPEN, _Y, _YAW = (_key(k) for k in _KEYS)


@njit(cache=True, nogil=True)
def _objects(
    lists: npt.NDArray[np.uint8],
    rows: int,
    open_: npt.NDArray[np.uint8],
    key_y: npt.NDArray[np.uint8],
    key_yaw: npt.NDArray[np.uint8],
) -> npt.NDArray[np.uint8]:
    """``[[x,y,yaw],...]`` (numbers and ``null`` only) as ``[{"x":x,"y":y,"yaw":yaw},...]``."""
    extra = open_.shape[0] - 1 + key_y.shape[0] - 1 + key_yaw.shape[0] - 1
    out = np.empty(lists.shape[0] + rows * extra, np.uint8)
    n = lists.shape[0]
    out[0] = lists[0]  # the outer '['
    o = 1
    i = 1
    comma = 0  # commas seen in the current row
    while i < n - 1:
        c = lists[i]
        if c == 91:  # '[': a row opens
            out[o : o + open_.shape[0]] = open_
            o += open_.shape[0]
            comma = 0
        elif c == 93:  # ']': it closes
            out[o] = 125
            o += 1
        elif c == 44 and comma < 2 and lists[i - 1] != 93:  # ',' between a row's numbers
            key = key_y if comma == 0 else key_yaw
            out[o : o + key.shape[0]] = key
            o += key.shape[0]
            comma += 1
        else:
            out[o] = c
            o += 1
        i += 1
    out[o] = lists[n - 1]  # the outer ']'
    return out[: o + 1]


@njit(cache=True, nogil=True)
def _int_pairs(pairs: npt.NDArray[np.int64]) -> npt.NDArray[np.uint8]:
    """``(N, 2)`` integers as ``[[a,b],...]``."""
    out = np.empty(2 + pairs.shape[0] * 46, np.uint8)  # '[', 2 x 20 digits + sign, ',[,]'
    digits = np.empty(20, np.uint8)
    out[0] = 91
    o = 1
    for i in range(pairs.shape[0]):
        if i > 0:
            out[o] = 44
            o += 1
        out[o] = 91
        o += 1
        for k in range(2):
            if k == 1:
                out[o] = 44
                o += 1
            value = pairs[i, k]
            if value < 0:
                out[o] = 45
                o += 1
            n = 0
            while True:  # digits, least significant first (abs: int64's minimum never a cell)
                digits[n] = 48 + abs(value % 10 if value >= 0 else -(value % -10))
                value = value // 10 if value >= 0 else -(value // -10)
                n += 1
                if value == 0:
                    break
            for d in range(n - 1, -1, -1):
                out[o] = digits[d]
                o += 1
        out[o] = 93
        o += 1
    out[o] = 93
    return out[: o + 1]


def cells_json(cells: npt.NDArray[np.int64]) -> Fragment:
    """``(N, 2)`` cells ``row, col`` as the answer's list of ``[row, col]``."""
    return Fragment(_int_pairs(np.ascontiguousarray(cells, np.int64)).tobytes())


def poses_json(poses: npt.NDArray[np.float64]) -> Fragment:
    """``(N, 3)`` poses ``x, y, yaw`` as the answer's list of pose objects."""
    # Non-finite numbers come out as null, as inf_nan_mode="null" writes them in to_json.
    lists = orjson.dumps(np.ascontiguousarray(poses, np.float64), option=_NUMPY)
    if poses.shape[0] == 0:
        return Fragment(lists)
    written = _objects(np.frombuffer(lists, np.uint8), poses.shape[0], _OPEN, _Y, _YAW)
    return Fragment(written.tobytes())


def to_json(answer: Any) -> bytes:
    """``answer``'s JSON (non-finite numbers as ``null``), its fragments in place."""
    fragments: list[bytes] = []

    def fallback(value: Any) -> str:
        if not isinstance(value, Fragment):
            raise TypeError(f"{type(value).__name__} is not JSON serializable")
        fragments.append(value.text)
        return _TOKEN

    body = pydantic_core.to_json(answer, inf_nan_mode="null", fallback=fallback)
    if not fragments:
        return body
    # The placeholders come out in the order the fragments were met: one pass puts them
    # all in place (a replace apiece scanned the whole answer each time: a batch of 100
    # plans, 300 fragments, spent more time there than in its searches' JSON).
    pieces = body.split(_PLACEHOLDER)
    if len(pieces) != len(fragments) + 1:
        raise AssertionError("an answer's fragments and their placeholders do not match")
    out = [pieces[0]]
    for text, piece in zip(fragments, pieces[1:], strict=True):
        out += (text, piece)
    return b"".join(out)


def warm_up() -> None:
    """Compile (or load) the pass before the first request needs it."""
    poses_json(np.zeros((1, 3)))
    cells_json(np.zeros((1, 2), np.int64))
