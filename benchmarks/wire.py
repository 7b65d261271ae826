"""A 1000x1000 probability layer on the wire, as base64 and as lists.

Encoding is what the service does: :func:`service.convert.layers_to_wire`,
then the JSON bytes of the response's ``layers`` object
(``pydantic_core.to_json``, as the service writes responses). Decoding is what a client does:
``json.loads``, then numpy (``np.frombuffer`` of the base64 bytes, or
``np.asarray`` of the rows). The floor is copying the raw float32 bytes once.
"""

from __future__ import annotations

import base64
import json
import time
from typing import Any

import numpy as np
import numpy.typing as npt
import pydantic_core

from benchmarks import maps
from benchmarks.common import (
    Config,
    Contender,
    Section,
    Table,
    fmt_ms,
    fmt_ratio,
    interleave,
    paired_ratio,
    stat,
)
from service.convert import layers_to_wire

__all__ = ["run"]


def _decode_base64(document: bytes) -> npt.NDArray[np.float32]:
    layer = json.loads(document)["probability"]
    data = base64.b64decode(layer["data"])
    return np.frombuffer(data, dtype="<f4").reshape(layer["shape"])


def _decode_list(document: bytes) -> npt.NDArray[np.float32]:
    return np.asarray(json.loads(document)["probability"], dtype=np.float32)


def run(config: Config) -> Section:
    started = time.perf_counter()
    size = 1000 if 1000 in config.sizes else max(config.sizes)
    m = maps.bench_map("noise10", size)
    cpgm_map = m.cpgm_map
    layer = cpgm_map.probability
    section = Section(
        "wire",
        "Layers on the wire",
        f"The {size}x{size} probability layer of {m.name} ({layer.nbytes / 2**20:.1f} MiB of "
        "float32). " + " ".join(__doc__.split("\n\n", 1)[1].split()) + " Times in ms, "
        f"median [min..max] of {config.repeats} interleaved rounds after {config.warmup} warm-up.",
    )
    documents: dict[str, bytes] = {}

    def encode(encoding: str) -> None:
        wire = layers_to_wire(cpgm_map, ["probability"], encoding)  # type: ignore[arg-type]
        documents[encoding] = pydantic_core.to_json(wire, inf_nan_mode="null")

    def to_model(encoding: str) -> None:
        layers_to_wire(cpgm_map, ["probability"], encoding)  # type: ignore[arg-type]

    encode("base64")
    encode("list")
    base64_doc, list_doc = documents["base64"], documents["list"]
    scratch = np.empty_like(layer)
    samples = interleave(
        [
            Contender("floor: copy the bytes", lambda: np.copyto(scratch, layer)),
            Contender("base64: to wire body", lambda: to_model("base64")),
            Contender("base64: encode to JSON", lambda: encode("base64")),
            Contender("base64: decode", lambda: _decode_base64(base64_doc)),
            Contender("list: to wire body", lambda: to_model("list")),
            Contender("list: encode to JSON", lambda: encode("list")),
            Contender("list: decode", lambda: _decode_list(list_doc)),
        ],
        config.repeats,
        config.warmup,
    )
    exact_base64 = bool(np.array_equal(_decode_base64(documents["base64"]), layer))
    exact_list = bool(np.array_equal(_decode_list(documents["list"]), layer))
    table = Table(
        "Encode and decode",
        ["step", "ms", "/ base64 encode", "document size", "round trip"],
    )
    reference = samples["base64: encode to JSON"]
    for name, values in samples.items():
        encoding = name.split(":")[0]
        size_text = f"{len(documents[encoding]) / 2**20:.1f} MiB" if encoding in documents else ""
        exact = {"base64": exact_base64, "list": exact_list}.get(encoding)
        table.rows.append(
            [
                name,
                fmt_ms(stat(values)),
                fmt_ratio(paired_ratio(values, reference), 1),
                size_text if "JSON" in name else "",
                "" if exact is None or "decode" not in name else "exact" if exact else "DIFFERS",
            ]
        )
    section.tables.append(table)
    enc = stat(samples["base64: encode to JSON"]).median * 1e3
    dec = stat(samples["base64: decode"]).median * 1e3
    section.target(
        "wire.base64-1000",
        f"encode {enc:.1f} ms, decode {dec:.1f} ms"
        + ("" if size == 1000 else f" (on {size}x{size})"),
        enc <= 20.0 and dec <= 20.0 and exact_base64 if size == 1000 else None,
    )
    raw: dict[str, Any] = {"seconds": samples, "bytes": {k: len(v) for k, v in documents.items()}}
    section.raw = raw
    section.seconds = time.perf_counter() - started
    return section
