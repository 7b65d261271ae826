"""Hostile map files, generated (hypothesis strategies): map_server YAML, images, MovingAI maps.

Each strategy starts from files a robot would send and breaks them the ways an attacker,
or a broken tool, would: values out of every bound and of every type, aliases and
anchors, nesting, tags, keys map_server does not read, long scalars, invalid text;
images in every format Pillow knows, truncated, with bytes flipped, with headers that
declare billions of pixels, with maxvals and chunk lengths out of range; MovingAI
headers that do not match their bodies. Sizes stay small (a few hundred KiB at most):
the limits of size are the table's own tests; these look for the next 500.
"""

from __future__ import annotations

import gzip
import io
import json
import struct
import zlib
from typing import Any

from hypothesis import strategies as st
from PIL import Image

__all__ = [
    "hostile_attachments",
    "hostile_images",
    "hostile_movingai",
    "hostile_payloads",
    "hostile_uploads",
    "hostile_yaml",
]

KEYS = ("image", "resolution", "origin", "negate", "occupied_thresh", "free_thresh", "mode")

# Numbers and near-numbers as YAML writes them: out of bounds, not finite, of other types.
_ODD_NUMBERS = [
    "1e308",
    "-1e308",
    "1e-300",
    "5e-324",
    "0",
    "-0.0",
    ".inf",
    "-.inf",
    ".nan",
    "1e9",
    "-1e9",
    "1.0e4",
    "1e-4",
    "0x10",
    "0o17",
    "1_000",
    "1:30",
    "2**64",
    "18446744073709551616",
    "true",
    "null",
    "~",
    "''",
    "[]",
    "{}",
    '"0.05"',
    "'12'",
    "!!float 1",
    "!!int '3'",
]
_NUMBERS = st.one_of(
    st.sampled_from(_ODD_NUMBERS),
    st.floats(allow_nan=False, allow_infinity=False).map(repr),
    st.integers(-(2**70), 2**70).map(str),
)
_SCALARS = st.one_of(
    _NUMBERS,
    st.sampled_from(["trinary", "scale", "raw", "fancy", "map.pgm", "../../etc/passwd", "yes"]),
    st.text(max_size=40).map(lambda text: '"' + text.replace("\\", "").replace('"', "") + '"'),
)
_TAGGED = st.sampled_from(
    [
        "!!python/object/apply:os.system ['true']",
        "!!python/name:os.system",
        "!!binary aGVsbG8=",
        "!!set {a, b}",
        "!!omap [a: 1]",
        "!custom 3",
        "!<tag:yaml.org,2002:str> x",
        "!!timestamp 2001-12-14",
    ]
)


def _value(draw: st.DrawFn, key: str) -> str:
    kind = draw(st.sampled_from(["scalar", "list", "nested", "tagged", "alias", "long", "block"]))
    if kind == "scalar":
        return draw(_SCALARS)
    if kind == "list":
        return "[" + ", ".join(draw(st.lists(_SCALARS, max_size=6))) + "]"
    if kind == "nested":
        depth = draw(st.integers(1, 200))
        return "[" * depth + draw(_SCALARS) + "]" * draw(st.integers(0, depth))
    if kind == "tagged":
        return draw(_TAGGED)
    if kind == "alias":
        return "*" + draw(st.sampled_from(["a", "b", "nope"]))
    if kind == "long":
        return draw(st.sampled_from(["x", "1", "[1, ", "- "])) * draw(st.integers(1, 70_000))
    return "\n" + "".join(f"  - {draw(_SCALARS)}\n" for _ in range(draw(st.integers(1, 5))))


@st.composite
def _documents(draw: st.DrawFn) -> str:
    """A map YAML, every key's value possibly hostile, keys possibly unknown or repeated."""
    fields = {"image": "map.pgm", "resolution": "0.05", "origin": "[0.0, 0.0, 0.0]"}
    lines = [f"{key}: {value}" for key, value in fields.items()]
    for _ in range(draw(st.integers(0, 6))):
        key = draw(st.one_of(st.sampled_from(KEYS), st.text(min_size=1, max_size=12)))
        key = key.replace("\n", " ").replace(":", "") or "k"
        line = f"{key}: {_value(draw, key)}"
        if draw(st.booleans()):
            lines.append(line)
        else:
            lines[draw(st.integers(0, len(lines) - 1))] = line
    if draw(st.booleans()):
        anchor = draw(st.sampled_from(["a", "b"]))
        width, depth = draw(st.integers(1, 9)), draw(st.integers(1, 7))
        lines.insert(0, f"{KEYS[0]}: &{anchor} [" + ", ".join(["x"] * width) + "]")
        for level in range(1, depth):
            aliases = ", ".join([f"*{anchor}"] * width)
            lines.insert(level, f"{KEYS[level % len(KEYS)]}: &{anchor}{level} [{aliases}]")
    return "\n".join(lines) + "\n" + draw(st.sampled_from(["", "---\nmore: 1\n", "...\n", "\t"]))


def _mutated(data: bytes, draw: st.DrawFn) -> bytes:
    """``data`` with a few bytes flipped, inserted, removed, or cut short."""
    buffer = bytearray(data)
    for _ in range(draw(st.integers(0, 6))):
        if not buffer:
            break
        at = draw(st.integers(0, len(buffer) - 1))
        action = draw(st.sampled_from(["flip", "insert", "delete", "cut"]))
        if action == "flip":
            buffer[at] = draw(st.integers(0, 255))
        elif action == "insert":
            buffer[at:at] = draw(st.binary(min_size=1, max_size=16))
        elif action == "delete":
            del buffer[at : at + draw(st.integers(1, 16))]
        else:
            del buffer[at:]
    return bytes(buffer)


@st.composite
def hostile_yaml(draw: st.DrawFn) -> bytes:
    """A ``yaml`` part: a hostile document, maybe with its bytes broken or not UTF-8."""
    data = draw(_documents()).encode("utf-8", "surrogatepass")
    kind = draw(st.sampled_from(["document", "mutated", "binary", "bom", "latin-1"]))
    if kind == "mutated":
        return _mutated(data, draw)
    if kind == "binary":
        return draw(st.binary(max_size=2048))
    if kind == "bom":
        return b"\xef\xbb\xbf" + data
    if kind == "latin-1":
        return data.replace(b"map.pgm", "m\xe4p.pgm".encode("latin-1"))
    return data


_MODES = {
    "PNG": ["1", "L", "LA", "P", "RGB", "RGBA", "I;16", "I"],
    "PPM": ["1", "L", "RGB", "I;16"],
    "BMP": ["1", "L", "P", "RGB"],
    "GIF": ["L", "P"],
    "TIFF": ["L", "RGB", "I;16", "F"],
    "JPEG": ["L", "RGB"],
    "WEBP": ["RGB", "RGBA"],
    "ICO": ["RGBA"],
}


def _saved(fmt: str, mode: str, width: int, height: int, seed: int) -> bytes:
    shades = bytes((seed * 7919 + i * 31) % 256 for i in range(width * height))
    picture = Image.frombytes("L", (width, height), shades).convert(mode)
    buffer = io.BytesIO()
    picture.save(buffer, format=fmt)
    return buffer.getvalue()


def _chunk(kind: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))


def _png_declaring(width: int, height: int, depth: int, colour: int) -> bytes:
    """A PNG whose header says ``width`` x ``height`` at ``depth`` bits, with 64 bytes of data."""
    ihdr = struct.pack(">IIBBBBB", width, height, depth, colour, 0, 0, 0)
    idat = zlib.compress(b"\0" * 64)
    return (
        b"\x89PNG\r\n\x1a\n" + _chunk(b"IHDR", ihdr) + _chunk(b"IDAT", idat) + _chunk(b"IEND", b"")
    )


_IMAGE_KINDS = ["saved", "mutated", "png-header", "pnm-header", "bmp-header", "plain"]
_PNM_MAGIC = ["P1", "P2", "P3", "P4", "P5", "P6", "P7", "Pf", "PyP"]
_PNM_MAXVAL = ["255", "0", "65535", "65536", "70000", "-1", "1", "x"]


@st.composite
def hostile_images(draw: st.DrawFn) -> bytes:
    """An ``image`` part: an image in any format, or a header that lies, or broken bytes."""
    kind = draw(st.sampled_from(_IMAGE_KINDS))
    dimension = st.one_of(st.integers(0, 64), st.integers(0, 2**32 - 1))
    if kind in ("saved", "mutated"):
        fmt = draw(st.sampled_from(sorted(_MODES)))
        mode = draw(st.sampled_from(_MODES[fmt]))
        size = draw(st.integers(1, 48)), draw(st.integers(1, 48))
        try:
            data = _saved(fmt, mode, *size, draw(st.integers(0, 1000)))
        except (OSError, ValueError, KeyError):  # a mode this format cannot save
            data = _saved("PNG", "L", *size, 0)
        return data if kind == "saved" else _mutated(data, draw)
    if kind == "png-header":
        depth = draw(st.sampled_from([1, 2, 4, 8, 16, 3, 0, 255]))
        colour = draw(st.sampled_from([0, 2, 3, 4, 6, 1, 7]))
        return _png_declaring(draw(dimension), draw(dimension), depth, colour)
    if kind == "pnm-header":
        magic, maxval = draw(st.sampled_from(_PNM_MAGIC)), draw(st.sampled_from(_PNM_MAXVAL))
        comment = draw(st.text(max_size=30)).replace("\n", " ")
        header = f"{magic}\n# {comment}\n{draw(dimension)} {draw(dimension)}\n{maxval}\n"
        return header.encode("utf-8", "replace") + draw(st.binary(max_size=512))
    if kind == "bmp-header":
        dib = draw(st.sampled_from([12, 40, 56, 108, 124, 0, 2**31]))
        width, height = (draw(st.integers(-(2**31), 2**31 - 1)) for _ in range(2))
        bits = draw(st.sampled_from([1, 4, 8, 16, 24, 32, 0, 65535]))
        fields = struct.pack("<IiiHH", dib, width, height, 1, bits)
        return b"BM" + struct.pack("<IHHI", 0, 0, 0, 54) + fields + draw(st.binary(max_size=256))
    columns, rows = draw(st.integers(1, 8)), draw(st.integers(1, 8))
    top = draw(st.integers(1, 70_000))
    values = draw(st.lists(st.integers(-5, 80_000), max_size=columns * rows + 4))
    return f"P2\n{columns} {rows}\n{top}\n{' '.join(map(str, values))}\n".encode()


@st.composite
def hostile_movingai(draw: st.DrawFn) -> bytes:
    """A ``movingai`` part: a header that may lie about its body, symbols of any kind."""
    height, width = draw(st.integers(0, 40)), draw(st.integers(0, 40))
    said_height = draw(st.sampled_from([str(height), str(height + 1), "-3", "x", "1e9", "0"]))
    said_width = draw(st.sampled_from([str(width), str(width - 1), "99999999", ""]))
    header = f"type octile\nheight {said_height}\nwidth {said_width}\nmap\n"
    symbols = st.sampled_from([*".G@TSW", "\u00e9", "\x00", "\t"])
    rows = ["".join(draw(st.lists(symbols, min_size=width, max_size=width))) for _ in range(height)]
    data = (header + "\n".join(rows) + "\n").encode("utf-8")
    return _mutated(data, draw) if draw(st.booleans()) else data


@st.composite
def hostile_uploads(draw: st.DrawFn) -> tuple[str, dict[str, Any]]:
    """``(route, multipart parts)``: map files, in the combinations the routes take and others."""
    route = draw(st.sampled_from(["/maps", "/plan", "/plan/batch"]))
    request: dict[str, Any] = {"robot": {"radius": 0.0}}
    if route == "/plan":
        request.update({"start": {"cell": [0, 0]}, "goal": {"cell": [1, 1]}})
    elif route == "/plan/batch":
        request["tasks"] = [{"start": {"cell": [0, 0]}, "goal": {"cell": [1, 1]}}]
    form = draw(st.sampled_from(["yaml+image", "image", "movingai", "yaml", "odd"]))
    parts: dict[str, Any] = {}
    if form in ("yaml+image", "yaml"):
        parts["yaml"] = ("map.yaml", draw(hostile_yaml()))
    if form in ("yaml+image", "image"):
        parts["image"] = ("map.pgm", draw(hostile_images()))
    if form in ("image", "movingai"):
        request["map"] = {"resolution": draw(st.sampled_from([0.05, 1.0, 1e-4, 1e4]))}
    if form == "movingai":
        parts["movingai"] = ("map.map", draw(hostile_movingai()))
    if form == "odd":
        name = draw(st.sampled_from(["image", "yaml", "movingai", "request", "other"]))
        parts[name] = ("x", draw(st.binary(max_size=512)))
    parts.setdefault("request", (None, _request_text(request, draw), "application/json"))
    return route, parts


def _request_text(request: dict[str, Any], draw: st.DrawFn) -> bytes:
    text = json.dumps(request).encode()
    return _mutated(text, draw) if draw(st.integers(0, 9)) == 0 else text


_JSON = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=20),
    lambda children: (
        st.lists(children, max_size=4) | st.dictionaries(st.text(max_size=10), children, max_size=4)
    ),
    max_leaves=12,
)
_ATTACHMENT_FIELDS = ("api_key", "request_id", "timeout_ms")


@st.composite
def hostile_attachments(draw: st.DrawFn, api_key: str) -> bytes | None:
    """A zenoh query's attachment: none, right (with ``api_key``, most often), or wrong in
    every way an attacker can make it."""
    kinds = ["right", "right", "right", "none", "fields", "json", "bytes", "deep", "digits"]
    kind = draw(st.sampled_from([*kinds, "surrogate"]))
    if kind == "none":
        return None
    if kind == "right":
        fields = {"api_key": api_key, "timeout_ms": draw(st.sampled_from([250, 5000, 1e-3]))}
        return json.dumps(fields).encode()
    if kind == "fields":
        fields = {
            name: draw(_JSON | st.just(250) | st.just(api_key) | st.just("robot-1"))
            for name in draw(st.sets(st.sampled_from([*_ATTACHMENT_FIELDS, "extra"])))
        }
        return json.dumps(fields, allow_nan=True).encode()
    if kind == "json":
        return json.dumps(draw(_JSON), allow_nan=True).encode()
    if kind == "bytes":
        return draw(st.binary(max_size=256))
    if kind == "deep":
        return draw(st.sampled_from([b"[", b"{", b'{"a":'])) * draw(st.integers(1, 6000))
    if kind == "digits":
        return b'{"timeout_ms": 1' + b"0" * draw(st.integers(1, 20_000)) + b"}"
    return b'{"' + draw(st.sampled_from(_ATTACHMENT_FIELDS)).encode() + b'": "\\ud800"}'


@st.composite
def hostile_payloads(draw: st.DrawFn) -> bytes | None:
    """A zenoh query's payload: none, JSON of any shape, a request broken, gzip, bytes."""
    kind = draw(st.sampled_from(["none", "json", "request", "gzip", "bytes", "image", "blank"]))
    if kind == "none":
        return None
    if kind == "json":
        return json.dumps(draw(_JSON), allow_nan=True).encode()
    request = {
        "map": {"grid": [[0, 0, 0], [0, 1, 0], [0, 0, 0]], "resolution": 0.1},
        "robot": {"radius": 0.0},
        "start": {"cell": [0, 0]},
        "goal": {"cell": [2, 2]},
    }
    if kind == "request":
        return _mutated(json.dumps(request).encode(), draw)
    if kind == "gzip":
        return gzip.compress(_mutated(json.dumps(request).encode(), draw))[
            : draw(st.integers(2, 400))
        ]
    if kind == "image":
        names = st.sampled_from(["layer", "legend", "scale", "max_size_px", "cpgm_id", "other"])
        odd = st.sampled_from([0.5, 2, 64, 1e-300, "zone", True, "yes"])
        options = {key: draw(_JSON | odd) for key in draw(st.sets(names))}
        return json.dumps(options, allow_nan=True).encode()
    if kind == "blank":
        return b" " * draw(st.integers(0, 4096))
    return draw(st.binary(max_size=512))
