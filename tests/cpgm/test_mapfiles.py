"""cpgm.mapfiles: MovingAI maps and scenarios, and ROS map_server YAML + image files.

The expected occupancy of every pixel is worked out by hand from nav2
map_server's rules (``loadMapFromFile``): shade = mean of the channels in [0, 1]
(alpha averaged in, in trinary mode), occ = 1 - shade (shade when negated);
trinary: occ > occupied_thresh -> 100, occ < free_thresh -> 0, else -1; scale:
not fully opaque -> -1, then the same two limits, else
rint((occ - free) / (occupied - free) * 100); the image's top row is the map's
last row.
"""

from __future__ import annotations

import io
import struct
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from cpgm import (
    InvalidInput,
    MapServerSettings,
    OccupancyMap,
    Pose2D,
    image_size,
    map_from_image,
    movingai_size,
    parse_map_yaml,
    parse_movingai,
    read_movingai,
    read_movingai_scenarios,
    read_ros_map,
)
from cpgm.mapfiles import MAP_YAML_KEYS
from tests.cpgm import reference
from tests.support.mapfiles import write_pgm, write_yaml

FREE, OCC, UNK = 0, 1, -1
SETTINGS = MapServerSettings(resolution=0.05)


# ------------------------------------------------------------------------ MovingAI
def write_movingai(path: Path, rows: list[str]) -> Path:
    header = f"type octile\nheight {len(rows)}\nwidth {len(rows[0])}\nmap\n"
    path.write_text(header + "\n".join(rows) + "\n")
    return path


def test_read_movingai_blocks_every_symbol_but_dot_and_g(tmp_path: Path) -> None:
    path = write_movingai(tmp_path / "tiny.map", ["..@T", "G.OS", "W..."])
    m = read_movingai(path)
    assert m.cells.tolist() == [[0, 0, 1, 1], [0, 0, 1, 1], [1, 0, 0, 0]]
    assert m.resolution == 1.0
    assert m.origin == Pose2D(0.0, 0.0, 0.0)
    assert m.shape == (3, 4)


def test_read_movingai_accepts_str_paths_and_trailing_blank_lines(tmp_path: Path) -> None:
    path = tmp_path / "tiny.map"
    path.write_text("type octile\nheight 2\nwidth 3\nmap\n.@.\n...\n\n")
    assert read_movingai(str(path)).cells.tolist() == [[0, 1, 0], [0, 0, 0]]


@pytest.mark.parametrize(
    "text",
    [
        "type octile\nheight 2\nwidth 3\n.@.\n...\n",  # no "map" line
        "type octile\nheight 3\nwidth 3\nmap\n.@.\n...\n",  # too few rows
        "type octile\nheight 2\nwidth 3\nmap\n.@..\n...\n",  # row too long
        "type octile\nwidth 3\nmap\n.@.\n...\n",  # no height
        "type octile\nheight two\nwidth 3\nmap\n.@.\n...\n",  # not a number
    ],
    ids=["no map line", "few rows", "long row", "no height", "bad height"],
)
def test_read_movingai_rejects_malformed_files(tmp_path: Path, text: str) -> None:
    path = tmp_path / "bad.map"
    path.write_text(text)
    with pytest.raises(InvalidInput):
        read_movingai(path)


def test_read_movingai_scenarios_swaps_x_and_y(tmp_path: Path) -> None:
    path = tmp_path / "tiny.scen"
    path.write_text(
        "version 1\n"
        "0\ttiny.map\t4\t3\t0\t1\t3\t2\t3.41421356\n"
        "2\ttiny.map\t4\t3\t3\t0\t1\t2\t2.82842712\n"
    )
    first, second = read_movingai_scenarios(path)
    assert (first.bucket, first.map_name) == (0, "tiny.map")
    assert first.start == (1, 0)  # x = 0 is the column, y = 1 the row
    assert first.goal == (2, 3)
    assert first.optimal_length == pytest.approx(3.41421356)
    assert second.bucket == 2
    assert (second.start, second.goal) == ((0, 3), (2, 1))


def test_the_benchmark_files_read_alike_both_ways(movingai_files: tuple[Path, Path]) -> None:
    map_path, scen_path = movingai_files
    m = read_movingai(map_path)
    np.testing.assert_array_equal(m.blocked, reference.parse_movingai_map(map_path))
    assert m.shape == (32, 32)
    ours = read_movingai_scenarios(scen_path)
    theirs = reference.parse_movingai_scen(scen_path)
    assert [(s.start, s.goal, s.optimal_length) for s in ours] == [
        (s.start, s.goal, s.optimal_length) for s in theirs
    ]
    assert all(s.map_name == "random-32-32-20.map" for s in ours)


# ----------------------------------------------------------------------- ROS maps
# Pixels, top image row first; the comments give occ = 1 - v / 255 (negate 0).
IMAGE = [
    [0, 255, 205],  # occ 1.0, 0.0, 0.19608
    [100, 80, 210],  # occ 0.60784, 0.68627, 0.17647
    [150, 120, 254],  # occ 0.41176, 0.52941, 0.00392
]
THRESHOLDS = {"occupied_thresh": 0.65, "free_thresh": 0.196}


def test_trinary_mode_without_negate(tmp_path: Path) -> None:
    write_pgm(tmp_path / "map.pgm", IMAGE)
    yaml_path = write_yaml(tmp_path / "map.yaml", "map.pgm", negate=0, **THRESHOLDS)
    m = read_ros_map(yaml_path)
    # ROS values per pixel: 100 0 -1 / -1 100 0 / -1 -1 0; flipped: last image row first.
    assert m.cells.tolist() == [
        [UNK, UNK, FREE],
        [UNK, OCC, FREE],
        [OCC, FREE, UNK],
    ]
    assert m.resolution == 0.05
    assert m.unknown == "obstacle"


def test_trinary_mode_with_negate(tmp_path: Path) -> None:
    # occ = v / 255: 0, 1, 0.80392 / 0.39216, 0.31373, 0.82353 / 0.58824, 0.47059, 0.99608.
    write_pgm(tmp_path / "map.pgm", IMAGE)
    yaml_path = write_yaml(tmp_path / "map.yaml", "map.pgm", negate=1, **THRESHOLDS)
    assert read_ros_map(yaml_path).cells.tolist() == [
        [UNK, UNK, OCC],
        [UNK, UNK, OCC],
        [FREE, OCC, OCC],
    ]


def test_scale_mode_without_negate(tmp_path: Path) -> None:
    # Between the limits: rint((occ - 0.196) / 0.454 * 100):
    #   v = 205: occ 0.19608 -> 0;   v = 100: 0.60784 -> 91;
    #   v = 150: 0.41176 -> 48;      v = 120: 0.52941 -> 73.
    write_pgm(tmp_path / "map.pgm", IMAGE)
    yaml_path = write_yaml(tmp_path / "map.yaml", "map.pgm", mode="scale", **THRESHOLDS)
    values = [[48, 73, 0], [91, 100, 0], [100, 0, 0]]  # map rows, flipped
    for threshold in (1, 48, 49, 73, 74, 91, 92, 100):
        expected = [[OCC if v >= threshold else FREE for v in row] for row in values]
        assert read_ros_map(yaml_path, occupied_threshold=threshold).cells.tolist() == expected
    # With the default threshold 65.
    assert read_ros_map(yaml_path).cells.tolist() == [
        [FREE, OCC, FREE],
        [OCC, OCC, FREE],
        [OCC, FREE, FREE],
    ]


def test_scale_mode_with_negate(tmp_path: Path) -> None:
    # occ = v / 255; between the limits:
    #   v = 100: 0.39216 -> rint(43.21) = 43;  v = 80: 0.31373 -> rint(25.93) = 26;
    #   v = 150: 0.58824 -> 86;                v = 120: 0.47059 -> 60.
    write_pgm(tmp_path / "map.pgm", IMAGE)
    yaml_path = write_yaml(tmp_path / "map.yaml", "map.pgm", mode="scale", negate=1, **THRESHOLDS)
    values = [[86, 60, 100], [43, 26, 100], [0, 100, 100]]
    for threshold in (26, 27, 43, 44, 60, 61, 86, 87):
        expected = [[OCC if v >= threshold else FREE for v in row] for row in values]
        assert read_ros_map(yaml_path, occupied_threshold=threshold).cells.tolist() == expected


def test_rows_are_flipped_and_the_origin_is_kept(tmp_path: Path) -> None:
    # One black pixel at the image's top left: the map's last row, column 0.
    write_pgm(tmp_path / "map.pgm", [[0, 255, 255], [255, 255, 255]])
    yaml_path = write_yaml(
        tmp_path / "map.yaml", "map.pgm", resolution=0.1, origin=[-1.5, 2.0, 0.0]
    )
    m = read_ros_map(yaml_path)
    assert m.cells.tolist() == [[FREE, FREE, FREE], [OCC, FREE, FREE]]
    assert m.origin == Pose2D(-1.5, 2.0, 0.0)
    assert m.resolution == 0.1
    # So the black pixel is at the top of the map drawn with y up, as in the image.
    assert m.world_to_cell(-1.45, 2.15) == (1, 0)


def test_default_thresholds_and_the_unknown_policy(tmp_path: Path) -> None:
    # Defaults occupied 0.65, free 0.25: v = 205 (occ 0.196) is free, v = 150 unknown.
    write_pgm(tmp_path / "map.pgm", [[205, 150, 0]])
    yaml_path = write_yaml(tmp_path / "map.yaml", "map.pgm")
    m = read_ros_map(yaml_path)
    assert m.cells.tolist() == [[FREE, UNK, OCC]]
    assert m.blocked.tolist() == [[False, True, True]]
    free = read_ros_map(yaml_path, unknown="free")
    assert free.blocked.tolist() == [[False, False, True]]
    assert free.map_id != m.map_id


def test_image_path_is_relative_to_the_yaml_file(tmp_path: Path) -> None:
    (tmp_path / "images").mkdir()
    write_pgm(tmp_path / "images" / "map.pgm", [[0, 255]])
    yaml_path = write_yaml(tmp_path / "map.yaml", "images/map.pgm")
    assert read_ros_map(str(yaml_path)).cells.tolist() == [[OCC, FREE]]


def test_sixteen_bit_pgm(tmp_path: Path) -> None:
    # Shades scale by 65535: 0 -> occ 1, 65535 -> occ 0, 0xCDCD -> occ 0.19608.
    write_pgm(tmp_path / "map.pgm", [[0, 65535, 0xCDCD]], maxval=65535)
    yaml_path = write_yaml(tmp_path / "map.yaml", "map.pgm", **THRESHOLDS)
    assert read_ros_map(yaml_path).cells.tolist() == [[OCC, FREE, UNK]]


def test_png_with_alpha_in_scale_mode_makes_non_opaque_pixels_unknown(tmp_path: Path) -> None:
    # (grey, alpha), top row first.
    pixels = [[(255, 255), (255, 128), (0, 0)], [(0, 255), (150, 255), (150, 254)]]
    image = Image.new("LA", (3, 2))
    for row, line in enumerate(pixels):
        for col, value in enumerate(line):
            image.putpixel((col, row), value)
    image.save(tmp_path / "map.png")
    yaml_path = write_yaml(tmp_path / "map.yaml", "map.png", mode="scale", **THRESHOLDS)
    # Opaque pixels: 255 -> free, 0 -> 100, 150 -> 48 (free at threshold 65).
    assert read_ros_map(yaml_path).cells.tolist() == [
        [OCC, FREE, UNK],
        [FREE, UNK, UNK],
    ]


def test_png_with_alpha_in_trinary_mode_averages_alpha_in(tmp_path: Path) -> None:
    # shade = (3 * grey + alpha) / 4 / 255:
    #   (255, 255) -> 1.0, occ 0 free;        (255, 0) -> 0.75, occ 0.25 unknown;
    #   (0, 255) -> 0.25, occ 0.75 occupied;  (0, 0) -> 0, occ 1 occupied.
    image = Image.new("LA", (4, 1))
    for col, value in enumerate([(255, 255), (255, 0), (0, 255), (0, 0)]):
        image.putpixel((col, 0), value)
    image.save(tmp_path / "map.png")
    yaml_path = write_yaml(tmp_path / "map.yaml", "map.png", **THRESHOLDS)
    assert read_ros_map(yaml_path).cells.tolist() == [[FREE, UNK, OCC, OCC]]


def test_colour_png_averages_its_channels(tmp_path: Path) -> None:
    # (255, 0, 0): shade 1/3, occ 2/3 > 0.65 occupied; (255, 255, 0): occ 1/3 unknown;
    # (255, 255, 250): occ 0.0065 free.
    image = Image.new("RGB", (3, 1))
    for col, value in enumerate([(255, 0, 0), (255, 255, 0), (255, 255, 250)]):
        image.putpixel((col, 0), value)
    image.save(tmp_path / "map.png")
    yaml_path = write_yaml(tmp_path / "map.yaml", "map.png", **THRESHOLDS)
    assert read_ros_map(yaml_path).cells.tolist() == [[OCC, UNK, FREE]]


def test_raw_mode_takes_pixel_values_as_occupancy(tmp_path: Path) -> None:
    # Values 0..100 are used as they are, anything above is unknown.
    write_pgm(tmp_path / "map.pgm", [[0, 64, 65, 100, 101, 255]])
    yaml_path = write_yaml(tmp_path / "map.yaml", "map.pgm", mode="raw")
    assert read_ros_map(yaml_path).cells.tolist() == [[FREE, FREE, OCC, OCC, UNK, UNK]]
    assert read_ros_map(yaml_path, occupied_threshold=64).cells.tolist() == [
        [FREE, OCC, OCC, OCC, UNK, UNK]
    ]


def test_a_ros_map_and_its_grid_share_a_map_id(tmp_path: Path) -> None:
    write_pgm(tmp_path / "map.pgm", [[0, 255, 205], [255, 255, 0]])
    yaml_path = write_yaml(
        tmp_path / "map.yaml", "map.pgm", resolution=0.05, origin=[1.0, 2.0, 0.3], **THRESHOLDS
    )
    m = read_ros_map(yaml_path)
    assert m.origin == Pose2D(1.0, 2.0, 0.3)
    grid = [[FREE, FREE, OCC], [OCC, FREE, UNK]]
    assert m.map_id == OccupancyMap.from_grid(grid, 0.05, (1, 2, 0.3)).map_id


@pytest.mark.parametrize(
    "fields",
    [
        {"mode": "fancy"},
        {"occupied_thresh": 0.2, "free_thresh": 0.3},
        {"free_thresh": -0.1},
        {"occupied_thresh": 1.5},
    ],
)
def test_bad_yaml_values_are_rejected(tmp_path: Path, fields: dict[str, object]) -> None:
    write_pgm(tmp_path / "map.pgm", [[0, 255]])
    yaml_path = write_yaml(tmp_path / "map.yaml", "map.pgm", **fields)
    with pytest.raises(InvalidInput):
        read_ros_map(yaml_path)


def test_yaml_without_image_or_resolution_is_rejected(tmp_path: Path) -> None:
    write_pgm(tmp_path / "map.pgm", [[0, 255]])
    (tmp_path / "no_image.yaml").write_text("resolution: 0.05\norigin: [0, 0, 0]\n")
    (tmp_path / "no_res.yaml").write_text("image: map.pgm\norigin: [0, 0, 0]\n")
    (tmp_path / "bad_res.yaml").write_text("image: map.pgm\nresolution: fine\n")
    for name in ("no_image.yaml", "no_res.yaml", "bad_res.yaml"):
        with pytest.raises(InvalidInput):
            read_ros_map(tmp_path / name)


# ------------------------------------------------------------- untrusted map files
def nested_aliases(keys: list[str]) -> str:
    """A billion laughs: under each key a list of nine aliases of the list before."""
    lines = [f"{keys[0]}: &a0 [x, x, x, x, x, x, x, x, x]"]
    lines += [f"{key}: &a{i} [{', '.join([f'*a{i - 1}'] * 9)}]" for i, key in enumerate(keys)][1:]
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (nested_aliases(list(MAP_YAML_KEYS)), "anchors"),
        (nested_aliases([f"a{i}" for i in range(8)]), "the key 'a0'"),
        ("image: m.pgm\nresolution: 0.05\norigin: &a [1, 2]\nmode: *a\n", "anchors"),
        ("image: m.pgm\nresolution: 0.05\nmode: *a\n", "aliases"),
        ("image: m.pgm\nresolution: 0.05\nextra: 1\n", "the key 'extra'"),
        ("image: m.pgm\nresolution: 0.05\nresolution: 0.1\n", "resolution twice"),
        ('image: m.pgm\nresolution: 0.05\norigin: "12"\n', "origin must be a list"),
        ("image: m.pgm\nresolution: 0.05\norigin: [1, 2, 3, 4]\n", "origin must be a list"),
        ("image: m.pgm\nresolution: 0.05\norigin: [1, [2], 3]\n", "no list or mapping inside"),
        ('image: m.pgm\nresolution: "0.05"\n', "resolution must be a number"),
        ("image: m.pgm\nresolution: true\n", "resolution must be a number"),
        ("image: m.pgm\nresolution: .inf\n", "resolution must be finite"),
        ("image: m.pgm\nresolution: 0.05\nnegate: 2\n", "negate must be 0 or 1"),
        ("image: !!python/object/apply:os.system [ls]\nresolution: 0.05\n", "plain value"),
        ("image: 12\nresolution: 0.05\n", "image must be"),
        ("[1, 2]", "must be a YAML mapping"),
        ("", "is empty"),
        ("image: m.pgm\nresolution: 0.05\n" + "[" * 5000, "no list or mapping inside"),
        ("image: m.pgm\n" + "\n".join(f"- {i}" for i in range(100)), "not valid YAML"),
    ],
)
def test_a_map_yaml_is_read_as_untrusted_input(text: str, message: str) -> None:
    with pytest.raises(InvalidInput, match=message) as caught:
        parse_map_yaml(text, "the yaml part")
    assert caught.value.message.startswith("the yaml part")
    assert len(caught.value.message) < 300
    assert len(str(caught.value.details)) < 200


def test_a_long_value_is_not_echoed_whole() -> None:
    with pytest.raises(InvalidInput) as caught:
        parse_map_yaml("image: m.pgm\nresolution: 0.05\nmode: " + "z" * 10_000 + "\n")
    assert len(str(caught.value.details)) < 100
    with pytest.raises(InvalidInput, match="over the 100 a map YAML may have"):
        parse_map_yaml("image: m.pgm\nresolution: 0.05\n# " + "z" * 100, max_chars=100)


def test_map_server_numbers_read_as_yaml_1_2_does() -> None:
    # PyYAML (YAML 1.1) reads 5e-2 as text; map_server's yaml-cpp as a number.
    _, settings = parse_map_yaml("image: m.pgm\nresolution: 5e-2\norigin: [-1e1, 2, 0]\n")
    assert settings.resolution == 0.05
    assert settings.origin == (-10.0, 2.0, 0.0)
    _, settings = parse_map_yaml("image: m.pgm\nresolution: 1\norigin: [0, 0]\nnegate: true\n")
    assert (settings.resolution, settings.origin, settings.negate) == (1.0, (0.0, 0.0, 0.0), True)


def test_the_yaml_checkpoint_is_called_for_every_value() -> None:
    calls: list[int] = []
    parse_map_yaml(
        "image: m.pgm\nresolution: 0.05\norigin: [0, 0, 0]\n", check=lambda: calls.append(1)
    )
    assert len(calls) == 1 + 2 * 3 + 3  # the mapping, three keys and values, three numbers


def _png_header(width: int, height: int) -> bytes:
    ihdr = struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + struct.pack(">I", 13) + b"IHDR" + ihdr + b"\0\0\0\0"


def test_image_sizes_come_from_the_header_alone() -> None:
    assert image_size(_png_header(20_000, 30_000)) == (20_000, 30_000)
    assert image_size(b"P5\n# a comment\n7 3\n255\n") == (7, 3)
    assert image_size(b"P1 5 4 ") == (5, 4)
    bmp = b"BM" + bytes(12) + struct.pack("<Iii", 40, 6, -9)
    assert image_size(bmp) == (6, 9)


@pytest.mark.parametrize("fmt", ["TIFF", "GIF", "JPEG", "WEBP", "ICO", "EPS"])
def test_only_the_formats_map_saver_writes_are_read(fmt: str) -> None:
    buffer = io.BytesIO()
    Image.new("RGB" if fmt == "EPS" else "L", (4, 4), 200).save(buffer, format=fmt)
    with pytest.raises(InvalidInput, match="is not an image in a format map_saver writes"):
        map_from_image(buffer.getvalue(), SETTINGS, source="the image part")


@pytest.mark.parametrize("fmt", ["PPM", "PNG", "BMP"])
def test_pgm_png_and_bmp_are_read(fmt: str) -> None:
    buffer = io.BytesIO()
    Image.new("L", (3, 2), 0).save(buffer, format=fmt)
    assert map_from_image(buffer.getvalue(), SETTINGS).cells.tolist() == [[OCC] * 3] * 2


@pytest.mark.parametrize(
    ("data", "message"),
    [
        (b"P5\n4 4\n255\n" + bytes(5), "could not be decoded as a PGM"),
        (b"P5\n2 2\n0\n" + bytes(4), "maxval must be 1 to 65535"),
        (b"P5\n2 2\n70000\n" + bytes(8), "maxval must be 1 to 65535"),
        (b"P2\n2 2\n10\n1 2 3 400\n", "could not be decoded as a PGM"),
        (b"P5\n", "no readable netpbm header"),
        (_png_header(4, 4), "could not be decoded as a PNG"),
        (_png_header(0, 4), "declares no pixels"),
        (b"\x89PNG\r\n\x1a\n", "truncated PNG"),
        (b"BM" + bytes(10), "truncated BMP"),
    ],
)
def test_every_decoder_error_names_the_part(data: bytes, message: str) -> None:
    with pytest.raises(InvalidInput, match=message) as caught:
        map_from_image(data, SETTINGS, source="the image part")
    assert caught.value.message.startswith("the image part")
    assert "object at 0x" not in caught.value.message


def test_the_image_checkpoint_stops_decoding() -> None:
    buffer = io.BytesIO()
    Image.new("L", (512, 512), 0).save(buffer, format="PNG")
    calls: list[int] = []

    class Stop(Exception):
        pass

    def check() -> None:
        calls.append(1)
        if len(calls) == 2:
            raise Stop

    with pytest.raises(Stop):
        map_from_image(buffer.getvalue(), SETTINGS, check=check)


def test_a_movingai_size_comes_from_its_header_and_its_body_is_ascii() -> None:
    header = b"type octile\nheight 8000\nwidth 9000\nmap\n"
    assert movingai_size(header) == (8000, 9000)
    with pytest.raises(InvalidInput, match="not ASCII"):
        parse_movingai("type octile\nheight 1\nwidth 1\nmap\né\n")
    with pytest.raises(InvalidInput, match="no 'map' line"):
        movingai_size(b"type octile\n" * 100 + b"map\n")


@pytest.mark.parametrize("text", ["image: m\x00.pgm\n", "image: \x07\nresolution: 1\n", "\ud800"])
def test_characters_yaml_does_not_take_are_invalid_input(text: str) -> None:
    # PyYAML's reader refuses them as its loader is made (the fuzzer found it: a 500).
    with pytest.raises(InvalidInput, match="is not valid YAML"):
        parse_map_yaml(text, "the yaml part")
