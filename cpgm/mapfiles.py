"""Map files: MovingAI ``.map``/``.scen`` and ROS map_server YAML + image.

Every reader treats its file as untrusted input: sizes are known from a header
before anything is decoded (:func:`image_size`, :func:`movingai_size`), a map
YAML is read by a loader that takes map_server's keys and nothing else (no
aliases, no anchors, no tags beyond plain scalars, a bounded size), images
are one of the formats map_server users save (:data:`IMAGE_FORMATS`), every
decoder failure is an :class:`~cpgm.InvalidInput` that names the file, and no
value from a file is repeated unbounded in an error. Work that grows with the
file takes a checkpoint (:mod:`cpgm.checkpoint`), called between bounded steps.

Pillow (images) and PyYAML (map YAML) are imported only when a ROS map is read.
"""

from __future__ import annotations

import functools
import io
import math
import re
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal, TypeAlias, TypeVar

import numpy as np
import numpy.typing as npt

from cpgm.checkpoint import Checkpoint, every_step
from cpgm.errors import InvalidInput
from cpgm.grid import FREE, OCCUPIED, OccupancyMap, UnknownPolicy

if TYPE_CHECKING:
    import PIL.Image

__all__ = [
    "IMAGE_FORMATS",
    "MAP_YAML_KEYS",
    "MAX_MAP_YAML_CHARS",
    "MapServerSettings",
    "Scenario",
    "image_size",
    "map_from_image",
    "movingai_size",
    "parse_map_yaml",
    "parse_movingai",
    "read_movingai",
    "read_movingai_scenarios",
    "read_ros_map",
]

MapServerMode: TypeAlias = Literal["trinary", "scale", "raw"]

_SHOWN_CHARS = 64
"""At most this much of a value from a file is repeated in an error."""


def _shown(value: object) -> str:
    """``repr(value)``, cut to a few dozen characters: a file's value, safe to echo."""
    text = repr(value)
    return text if len(text) <= _SHOWN_CHARS else text[: _SHOWN_CHARS - 3] + "..."


# ------------------------------------------------------------------------ MovingAI
_MOVINGAI_PASSABLE = b".G"
_MOVINGAI_HEADER_LINES = 8
"""A MovingAI header is ``type``, ``height``, ``width``, then ``map``."""
_MOVINGAI_BAND_ROWS = 512


def read_movingai(path: str | Path, resolution: float = 1.0) -> OccupancyMap:
    """Read a MovingAI ``.map`` file: ``.`` and ``G`` passable, any other symbol blocked.

    Text row ``i`` becomes grid row ``i``; the format has no scale, so each cell
    is ``resolution`` [m] (1 m by default).
    """
    path = Path(path)
    return parse_movingai(path.read_bytes(), resolution, path.name)


def movingai_size(document: str | bytes, source: str = "MovingAI map") -> tuple[int, int]:
    """``(height, width)`` [cells] of a MovingAI ``.map``, from its header alone.

    Only the first few lines are read, so the size of a large map is known (and
    can be refused) before its body is looked at.

    >>> movingai_size(b"type octile\\nheight 2\\nwidth 3\\nmap\\n.@.\\n...\\n")
    (2, 3)
    """
    height, width, _ = _movingai_header(_ascii(document, source), source)
    return height, width


def parse_movingai(
    document: str | bytes,
    resolution: float = 1.0,
    source: str = "MovingAI map",
    *,
    check: Checkpoint | None = None,
) -> OccupancyMap:
    """The map of a MovingAI ``.map`` document (text or its bytes), each cell ``resolution`` [m].

    The symbols must be ASCII. ``check`` is called between bands of rows.
    """
    check = every_step(check)
    data = _ascii(document, source)
    height, width, body_at = _movingai_header(data, source)
    rows = [row.rstrip(b"\r") for row in data[body_at:].split(b"\n")]
    rows = [row for row in rows if row.strip()]
    if len(rows) != height or any(len(row) != width for row in rows):
        raise InvalidInput(
            f"{source}: the body does not match its height and width",
            height=height,
            width=width,
            rows=len(rows),
        )
    passable = np.full(256, OCCUPIED, np.int8)
    passable[np.frombuffer(_MOVINGAI_PASSABLE, np.uint8)] = FREE
    grid = np.empty((height, width), np.int8)
    for start in range(0, height, _MOVINGAI_BAND_ROWS):
        check()
        band = rows[start : start + _MOVINGAI_BAND_ROWS]
        symbols = np.frombuffer(b"".join(band), np.uint8).reshape(len(band), width)
        grid[start : start + len(band)] = passable[symbols]
    return OccupancyMap.from_grid(grid, resolution=resolution)


def _ascii(document: str | bytes, source: str) -> bytes:
    if isinstance(document, bytes):
        if not document.isascii():
            raise InvalidInput(f"{source} is not a MovingAI .map (not ASCII text)")
        return document
    try:
        return document.encode("ascii")
    except UnicodeEncodeError:
        raise InvalidInput(f"{source} is not a MovingAI .map (not ASCII text)") from None


def _movingai_header(data: bytes, source: str) -> tuple[int, int, int]:
    """``(height, width, offset of the body)`` of a MovingAI document."""
    header: dict[bytes, bytes] = {}
    offset = 0
    body_at = None
    for _ in range(_MOVINGAI_HEADER_LINES):
        end = data.find(b"\n", offset)
        end = len(data) if end < 0 else end
        words = data[offset:end].split()
        offset = end + 1
        if words == [b"map"]:
            body_at = offset
            break
        if len(words) == 2:
            header[words[0]] = words[1]
        if offset > len(data):
            break
    if body_at is None:
        raise InvalidInput(
            f"{source} has no 'map' line after its header (type, height, width)", path=source
        )
    try:
        height, width = int(header[b"height"]), int(header[b"width"])
    except (KeyError, ValueError):
        raise InvalidInput(f"{source} needs integer 'height' and 'width' lines") from None
    if height < 1 or width < 1:
        raise InvalidInput(f"{source}: height and width must be >= 1", height=height, width=width)
    return height, width, body_at


@dataclass(frozen=True, slots=True)
class Scenario:
    """One line of a MovingAI ``.scen`` file; cells as ``(row, col)``."""

    bucket: int
    map_name: str
    start: tuple[int, int]
    goal: tuple[int, int]
    optimal_length: float


def read_movingai_scenarios(path: str | Path) -> list[Scenario]:
    """Read a MovingAI ``.scen`` (version 1) file; its x is the column and y the row."""
    scenarios = []
    for line in Path(path).read_text().splitlines():
        fields = line.split("\t")
        if len(fields) != 9:
            continue  # the "version 1" header
        bucket, name, _w, _h, sx, sy, gx, gy, length = fields
        scenarios.append(
            Scenario(int(bucket), name, (int(sy), int(sx)), (int(gy), int(gx)), float(length))
        )
    return scenarios


# ------------------------------------------------------------------- map_server YAML
MAP_YAML_KEYS = (
    "image",
    "resolution",
    "origin",
    "negate",
    "occupied_thresh",
    "free_thresh",
    "mode",
)
"""The keys map_server reads from a map YAML; any other is refused."""
MAX_MAP_YAML_CHARS = 65_536
"""Default bound on a map YAML's length; map_saver writes about 150 characters."""
_MAX_YAML_NODES = 32
"""Values in a map YAML at most: seven keys, their values and an origin of three."""
_YAML_STR = "tag:yaml.org,2002:str"
_YAML_SEQ = "tag:yaml.org,2002:seq"
_YAML_SCALARS = frozenset(
    f"tag:yaml.org,2002:{name}" for name in ("str", "int", "float", "bool", "null")
)
# YAML 1.2's float (yaml-cpp's, so map_server's): PyYAML (YAML 1.1) reads 1e-3 as text.
_YAML12_NUMBER = re.compile(r"[-+]?(\.[0-9]+|[0-9]+(\.[0-9]*)?)([eE][-+]?[0-9]+)?")


@dataclass(frozen=True, slots=True)
class MapServerSettings:
    """How nav2's map_server reads a map image: the YAML's keys, but ``image``."""

    resolution: float
    """Cell edge [m]."""
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """``x, y`` [m] and ``yaw`` [rad] of the image's bottom-left corner."""
    negate: bool = False
    occupied_thresh: float = 0.65
    free_thresh: float = 0.25
    mode: MapServerMode = "trinary"

    def __post_init__(self) -> None:
        if self.mode not in ("trinary", "scale", "raw"):
            raise InvalidInput(
                'map mode must be "trinary", "scale" or "raw"', mode=_shown(self.mode)
            )
        if not 0.0 <= self.free_thresh <= self.occupied_thresh <= 1.0:
            raise InvalidInput(
                "map thresholds must satisfy 0 <= free_thresh <= occupied_thresh <= 1",
                free_thresh=self.free_thresh,
                occupied_thresh=self.occupied_thresh,
            )


def read_ros_map(
    yaml_path: str | Path,
    occupied_threshold: int = 65,
    unknown: UnknownPolicy = "obstacle",
) -> OccupancyMap:
    """Read a ROS map_server map (YAML + PGM/PNG/BMP) as nav2's map_server does.

    YAML keys (:data:`MAP_YAML_KEYS`): ``image`` (relative to the YAML file),
    ``resolution``, ``origin`` ``[x, y, yaw]``, ``negate`` (default 0),
    ``occupied_thresh`` (default 0.65), ``free_thresh`` (default 0.25), ``mode``
    ``trinary`` (default), ``scale`` or ``raw``; the image as
    :func:`map_from_image` reads it.
    """
    yaml_path = Path(yaml_path)
    try:
        text = yaml_path.read_text()
    except UnicodeDecodeError:
        raise InvalidInput(
            f"{yaml_path.name} is not a map YAML (it looks like an image): give the map's "
            ".yaml file, which names its image",
            path=str(yaml_path),
        ) from None
    image, settings = parse_map_yaml(text, str(yaml_path))
    return map_from_image(
        yaml_path.parent / image, settings, occupied_threshold, unknown, source=image
    )


def parse_map_yaml(
    text: str,
    source: str = "map YAML",
    *,
    max_chars: int = MAX_MAP_YAML_CHARS,
    check: Checkpoint | None = None,
) -> tuple[str, MapServerSettings]:
    """The image file name and the settings of a map_server YAML document.

    The document is a mapping of :data:`MAP_YAML_KEYS` (each at most once) to
    plain values: ``image`` and ``mode`` text, ``origin`` a list of two or three
    numbers, ``negate`` 0, 1 or a boolean, the others numbers (finite; YAML 1.2
    spellings such as ``1e-3`` too, as map_server reads them). Aliases, anchors
    and tags are refused; so is a document over ``max_chars`` characters.
    ``check`` is called for every value read.

    >>> parse_map_yaml("image: map.pgm\\nresolution: 0.05\\norigin: [-1, 2.5, 0]\\n")[1].origin
    (-1.0, 2.5, 0.0)
    """
    if len(text) > max_chars:
        raise InvalidInput(
            f"{source} is {len(text)} characters long, over the {max_chars} a map YAML may "
            "have (map_server's keys take a few lines)",
            characters=len(text),
            max_characters=max_chars,
        )
    meta = _load_map_yaml(text, source, every_step(check))
    missing = [key for key in ("image", "resolution") if key not in meta]
    if missing:
        raise InvalidInput(
            f"{source} needs {' and '.join(missing)} (and an origin [x, y, yaw])", path=source
        )
    image = meta["image"]
    if not isinstance(image, str) or not image:
        raise InvalidInput(f"{source}: image must be the image's file name", path=source)
    origin = meta.get("origin", (0.0, 0.0, 0.0))
    assert isinstance(origin, tuple)
    x, y, yaw = (*origin, 0.0) if len(origin) == 2 else origin
    try:
        # Its bounds are the map's (OccupancyMap), or the caller's (the service's JSON bounds).
        settings = MapServerSettings(
            resolution=_typed(meta, "resolution", float, 0.0),
            origin=(x, y, yaw),
            negate=_typed(meta, "negate", bool, False),
            occupied_thresh=_typed(meta, "occupied_thresh", float, 0.65),
            free_thresh=_typed(meta, "free_thresh", float, 0.25),
            mode=_typed(meta, "mode", str, "trinary"),  # type: ignore[arg-type]
        )
    except InvalidInput as exc:
        raise InvalidInput(f"{source}: {exc.message}", **exc.details) from None
    return image, settings


_T = TypeVar("_T")


def _typed(meta: dict[str, object], key: str, kind: type[_T], default: _T) -> _T:
    """``meta[key]`` (already of its type: :func:`_yaml_value`), or ``default``."""
    value = meta.get(key, default)
    assert isinstance(value, kind)
    return value


def _load_map_yaml(text: str, source: str, check: Checkpoint) -> dict[str, object]:
    """The map YAML's keys and values, typed, from a loader that builds nothing else."""
    import yaml  # noqa: PLC0415 - only map files need it

    seen: list[str] = []

    def check_key(node: Any) -> None:
        # Called as soon as a key of the document's mapping is read, before its value.
        if not (isinstance(node, yaml.ScalarNode) and node.tag == _YAML_STR):
            raise InvalidInput(f"{source}: keys must be plain names ({', '.join(MAP_YAML_KEYS)})")
        if node.value not in MAP_YAML_KEYS:
            raise InvalidInput(
                f"{source} has the key {_shown(node.value)}, which map_server does not read: "
                f"its keys are {', '.join(MAP_YAML_KEYS)}",
                key=_shown(node.value),
            )
        if node.value in seen:
            raise InvalidInput(f"{source} gives {node.value} twice", key=node.value)
        seen.append(node.value)

    try:
        # The reader checks the characters as the loader is made: inside the try too.
        loader = _bounded_loader()(text, check, check_key)
    except yaml.YAMLError as exc:
        raise InvalidInput(f"{source} is not valid YAML: {_yaml_problem(exc)}") from None
    try:
        root = loader.get_single_node()
        if root is None:
            raise InvalidInput(f"{source} is empty: it needs image, resolution and origin")
        if not isinstance(root, yaml.MappingNode):
            raise InvalidInput(
                f"{source} must be a YAML mapping of map_server keys ({', '.join(MAP_YAML_KEYS)})"
            )
        return {
            key.value: _yaml_value(loader, key.value, value, source) for key, value in root.value
        }
    except yaml.YAMLError as exc:
        raise InvalidInput(f"{source} is not valid YAML: {_yaml_problem(exc)}") from None
    finally:
        loader.dispose()


def _yaml_value(loader: Any, key: str, node: Any, source: str) -> object:
    """The value of ``key``, of the type map_server reads it as."""
    import yaml  # noqa: PLC0415 - only map files need it

    if key == "origin":
        if not (
            isinstance(node, yaml.SequenceNode)
            and node.tag == _YAML_SEQ
            and len(node.value) in (2, 3)
        ):
            raise InvalidInput(f"{source}: origin must be a list [x, y] or [x, y, yaw] of numbers")
        return tuple(_yaml_number(loader, "origin", item, source) for item in node.value)
    if key in ("resolution", "occupied_thresh", "free_thresh"):
        return _yaml_number(loader, key, node, source)
    value = _yaml_scalar(loader, key, node, source)
    if key == "negate":
        if type(value) not in (bool, int) or value not in (0, 1):
            raise InvalidInput(f"{source}: negate must be 0 or 1", negate=_shown(value))
        return bool(value)
    if not isinstance(value, str):
        what = "the image's file name" if key == "image" else 'one of "trinary", "scale", "raw"'
        raise InvalidInput(f"{source}: {key} must be {what}", **{key: _shown(value)})
    return value


def _yaml_scalar(loader: Any, key: str, node: Any, source: str) -> object:
    import yaml  # noqa: PLC0415 - only map files need it

    if not (isinstance(node, yaml.ScalarNode) and node.tag in _YAML_SCALARS):
        raise InvalidInput(f"{source}: {key} must be a plain value, not a list or a mapping")
    return loader.construct_object(node)


def _yaml_number(loader: Any, key: str, node: Any, source: str) -> float:
    value = _yaml_scalar(loader, key, node, source)
    if isinstance(value, str) and node.style is None and _YAML12_NUMBER.fullmatch(value):
        value = float(value)
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise InvalidInput(f"{source}: {key} must be a number", **{key: _shown(value)})
    number = float(value)
    if not math.isfinite(number):
        raise InvalidInput(f"{source}: {key} must be finite", **{key: _shown(value)})
    return number


def _yaml_problem(exc: Exception) -> str:
    """What PyYAML found wrong, and where, in a bounded message."""
    problem = getattr(exc, "problem", None) or str(exc)
    mark = getattr(exc, "problem_mark", None)
    where = "" if mark is None else f" (line {mark.line + 1}, column {mark.column + 1})"
    problem = problem if len(problem) <= 120 else problem[:117] + "..."
    return problem + where


@functools.cache
def _bounded_loader() -> Callable[[str, Checkpoint, Callable[[Any], None]], Any]:
    """PyYAML's safe loader, composing at most :data:`_MAX_YAML_NODES` nodes, no alias or
    anchor, and handing each key of the document's mapping to ``check_key`` as it is read.

    Built once, when a first map YAML is read.
    """
    import yaml  # noqa: PLC0415 - only map files need it
    from yaml.composer import ComposerError  # noqa: PLC0415
    from yaml.scanner import ScannerError  # noqa: PLC0415

    class BoundedLoader(yaml.SafeLoader):
        def __init__(
            self, stream: str, check: Checkpoint, check_key: Callable[[Any], None]
        ) -> None:
            super().__init__(stream)
            self._check = check
            self._check_key = check_key
            self._nodes = 0
            self._depth = 0

        def fetch_flow_collection_start(self, token_class: Any) -> None:
            # A map YAML's one flow collection is its origin: [x, y, yaw]. Deeper ones cost
            # PyYAML's scanner time in their depth before any node is composed.
            if self.flow_level >= 1:
                raise ScannerError(None, None, "no list or mapping inside [...] or {...} in a "
                                   "map YAML", self.get_mark())  # fmt: skip
            super().fetch_flow_collection_start(token_class)

        def compose_node(self, parent: Any, index: Any) -> Any:
            event: Any = self.peek_event()  # type: ignore[no-untyped-call]
            mark: Any = event.start_mark
            problem = None
            if isinstance(event, yaml.AliasEvent):
                problem = "aliases (*name) are not taken in a map YAML"
            elif getattr(event, "anchor", None) is not None:
                problem = "anchors (&name) are not taken in a map YAML"
            self._nodes += 1
            if self._nodes > _MAX_YAML_NODES:
                problem = f"more than {_MAX_YAML_NODES} values: a map YAML has map_server's keys"
            if problem is not None:
                raise ComposerError(None, None, problem, mark)
            self._check()
            self._depth += 1
            try:
                node = super().compose_node(parent, index)
            finally:
                self._depth -= 1
            if self._depth == 1 and index is None and isinstance(parent, yaml.MappingNode):
                self._check_key(node)  # a key of the document's mapping
            return node

    return BoundedLoader


# ------------------------------------------------------------------------- images
IMAGE_FORMATS = ("PGM", "PNG", "BMP")
"""The image formats read: those nav2's map_saver writes (``--fmt pgm|png|bmp``), which
map_server and ROS 1's map_server both read. PGM stands for the whole netpbm family of
P1 to P6 (PBM, PGM, PPM), as Pillow reads it; anything else (TIFF, JPEG, GIF, WEBP,
EPS...) is refused before a decoder sees it."""
_PIL_FORMAT = {"PGM": "PPM", "PNG": "PNG", "BMP": "BMP"}
_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_PNM_HEADER_BYTES = 4096
_BAND_ROWS = 256


def image_size(image: bytes, source: str = "the map image") -> tuple[int, int]:
    """``(width, height)`` [px] of a PGM, PNG or BMP file's bytes, from its header alone.

    Nothing is decoded, so a picture too large to decode can be refused first.

    >>> image_size(b"P5\\n3 2\\n255\\n" + bytes(6))
    (3, 2)
    """
    _, width, height = _image_header(image, source)
    return width, height


def map_from_image(
    image: str | Path | bytes,
    settings: MapServerSettings,
    occupied_threshold: int = 65,
    unknown: UnknownPolicy = "obstacle",
    *,
    source: str = "the map image",
    check: Checkpoint | None = None,
) -> OccupancyMap:
    """The map of a map_server image (a path or the file's bytes), read as nav2 does.

    A pixel's shade is the mean of its colour channels in [0, 1] (trinary mode
    averages alpha in too; in scale mode a pixel that is not fully opaque is
    unknown); ``occ = shade`` when negated, ``1 - shade`` otherwise. The image's
    top row is the map's last row, so that row 0 is at ``origin.y``. The
    resulting ROS values are read with ``occupied_threshold`` as by
    :meth:`OccupancyMap.from_ros`. The image must be one of :data:`IMAGE_FORMATS`;
    ``source`` names it in errors, and ``check`` is called between bounded steps
    of decoding and conversion.
    """
    check = every_step(check)
    if isinstance(image, bytes):
        data = image
    else:
        try:
            data = Path(image).read_bytes()
        except OSError as exc:
            raise InvalidInput(f"{source} cannot be read: {exc.strerror or exc}") from None
    pixels, scale, has_alpha = _read_pixels(data, source, check)
    height, width = int(pixels.shape[0]), int(pixels.shape[1])
    values = np.empty((height, width), np.int8)
    # Row bands: the float64 work arrays (~50 bytes a pixel) exist for one band at a time.
    for start in range(0, height, _BAND_ROWS):
        check()
        band = slice(start, start + _BAND_ROWS)
        shade, opaque = _shade(
            pixels[band], scale, has_alpha, average_alpha=settings.mode == "trinary"
        )
        values[band] = _map_server_values(
            shade,
            opaque,
            settings.negate,
            settings.occupied_thresh,
            settings.free_thresh,
            settings.mode,
        )
    return OccupancyMap.from_ros(
        values[::-1].reshape(-1),
        width,
        height,
        settings.resolution,
        settings.origin,
        occupied_threshold,
        unknown,
    )


def _image_header(data: bytes, source: str) -> tuple[str, int, int]:
    """``(format, width, height)`` from the first bytes of a PGM, PNG or BMP file."""
    formats = ", ".join(IMAGE_FORMATS)
    if data.startswith(_PNG_SIGNATURE):
        if len(data) < 24 or data[12:16] != b"IHDR":
            raise InvalidInput(f"{source} is a truncated PNG (no IHDR header)")
        fmt = "PNG"
        width, height = int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")
    elif data[:1] == b"P" and data[1:2] in (b"1", b"2", b"3", b"4", b"5", b"6"):
        fmt = "PGM"
        width, height = _pnm_size(data, source)
    elif data.startswith(b"BM"):
        fmt = "BMP"
        width, height = _bmp_size(data, source)
    else:
        raise InvalidInput(
            f"{source} is not an image in a format map_saver writes ({formats}): "
            "convert it, e.g. to PGM or PNG"
        )
    if width < 1 or height < 1:
        raise InvalidInput(f"{source} declares no pixels", width=width, height=height)
    return fmt, width, height


def _pnm_size(data: bytes, source: str) -> tuple[int, int]:
    """Width and height of a netpbm header (P1..P6), and its maxval checked."""
    head = data[:_PNM_HEADER_BYTES]
    tokens: list[bytes] = []
    wanted = 2 if head[1:2] in (b"1", b"4") else 3
    at = 2
    while len(tokens) < wanted:
        while at < len(head) and head[at : at + 1].isspace():
            at += 1
        if head[at : at + 1] == b"#":
            end = head.find(b"\n", at)
            if end < 0:
                break
            at = end + 1
            continue
        start = at
        while at < len(head) and head[at : at + 1].isdigit():
            at += 1
        if at == start:
            break
        tokens.append(head[start:at])
    if len(tokens) < wanted or len(tokens[0]) > 9 or len(tokens[1]) > 9:
        raise InvalidInput(
            f"{source} has no readable netpbm header (P{chr(head[1])} width height"
            f"{' maxval' if wanted == 3 else ''})"
        )
    if wanted == 3 and not 0 < int(tokens[2]) < 65536:
        raise InvalidInput(
            f"{source}: a PGM maxval must be 1 to 65535", maxval=_shown(tokens[2].decode())
        )
    return int(tokens[0]), int(tokens[1])


def _bmp_size(data: bytes, source: str) -> tuple[int, int]:
    if len(data) < 26:
        raise InvalidInput(f"{source} is a truncated BMP (no header)")
    if int.from_bytes(data[14:18], "little") == 12:  # OS/2 BITMAPCOREHEADER
        return int.from_bytes(data[18:20], "little"), int.from_bytes(data[20:22], "little")
    width = int.from_bytes(data[18:22], "little", signed=True)
    height = int.from_bytes(data[22:26], "little", signed=True)
    return width, abs(height)  # a negative height is stored top row first


class _CheckedReader(io.BytesIO):
    """The file's bytes, read by the decoder in blocks, with a checkpoint before each one."""

    def __init__(self, data: bytes, check: Checkpoint) -> None:
        super().__init__(data)
        self._check = check
        self.stopped: BaseException | None = None

    def read(self, size: int | None = -1) -> bytes:
        try:
            self._check()
        except BaseException as exc:
            self.stopped = exc
            raise
        return super().read(size)


def _decoded(data: bytes, source: str, check: Checkpoint) -> PIL.Image.Image:
    """The image decoded by Pillow, restricted to its format; InvalidInput when it cannot be."""
    from PIL import Image, UnidentifiedImageError  # noqa: PLC0415 - only map files need it

    fmt, _, _ = _image_header(data, source)
    reader = _CheckedReader(data, check)
    try:
        picture = Image.open(reader, formats=[_PIL_FORMAT[fmt]])
        picture.load()
    except MemoryError:
        raise
    except Exception as exc:
        if reader.stopped is not None:
            raise  # the checkpoint stopped it: the caller's reason, not the file's
        # Pillow names the file object in some messages: say what failed instead.
        reason = "its header is malformed" if isinstance(exc, UnidentifiedImageError) else str(exc)
        reason = reason or type(exc).__name__
        reason = reason if len(reason) <= 120 else reason[:117] + "..."
        raise InvalidInput(f"{source} could not be decoded as a {fmt}: {reason}") from None
    return picture


def _read_pixels(
    data: bytes, source: str, check: Checkpoint
) -> tuple[npt.NDArray[np.generic], float, bool]:
    """The decoded pixels as integers (rows, cols[, channels]), their full scale, and
    whether the last channel is alpha."""
    with _decoded(data, source, check) as picture:
        if picture.mode.startswith("I;16") or picture.mode == "I":
            return np.asarray(picture), 65535.0, False
        has_alpha = "A" in picture.getbands() or "transparency" in picture.info
        if picture.mode == "L" and not has_alpha:
            # Kept gray (1 byte a pixel); _shade gives it the RGB channels convert("RGB") would.
            return np.asarray(picture)[..., np.newaxis], 255.0, False
        check()
        return np.asarray(picture.convert("RGBA" if has_alpha else "RGB")), 255.0, has_alpha


def _shade(
    pixels: npt.NDArray[np.generic], scale: float, has_alpha: bool, *, average_alpha: bool
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.bool_]]:
    """Per pixel: mean channel value in [0, 1], and whether the pixel is fully opaque."""
    if pixels.ndim == 2:
        gray = pixels.astype(np.float64) / scale
        return gray, np.ones(gray.shape, np.bool_)
    if pixels.shape[2] == 1:  # gray: the three equal channels of its RGB conversion
        pixels = np.repeat(pixels, 3, axis=2)
    values = pixels.astype(np.float64)
    values /= scale
    opaque = values[..., 3] >= 1.0 if has_alpha else np.ones(values.shape[:2], np.bool_)
    channels = values if has_alpha and average_alpha else values[..., :3]
    return channels.mean(axis=2), opaque


def _map_server_values(
    shade: npt.NDArray[np.float64],
    opaque: npt.NDArray[np.bool_],
    negate: bool,
    occupied_thresh: float,
    free_thresh: float,
    mode: str,
) -> npt.NDArray[np.int8]:
    """ROS OccupancyGrid values (-1, 0..100) of each pixel, image rows top first."""
    if mode == "raw":
        raw = np.round(shade * 255.0)
        return np.where((raw >= 0) & (raw <= 100), raw, -1).astype(np.int8)
    occ = shade if negate else 1.0 - shade
    values = np.full(shade.shape, -1, np.int8)
    if mode == "scale":
        band = occupied_thresh - free_thresh
        if band > 0:
            scaled = np.rint((occ - free_thresh) / band * 100.0)
            values = np.clip(scaled, 0, 100).astype(np.int8)
    values[occ < free_thresh] = 0
    values[occ > occupied_thresh] = 100
    if mode == "scale":
        values[~opaque] = -1
    return values
