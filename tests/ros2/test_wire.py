"""Byte-level: key expressions, liveliness tokens, QoS chunks and attachments.

Expected values come from rmw_zenoh, not from this code:

- ros2/rmw_zenoh ``docs/design.md`` @ 2feea92b2e423b74ae2a4c0171c56ac851db45af, its
  examples ("Topic and Service name mapping to Zenoh key expressions", "Graph Cache").
- ``rmw_zenoh_cpp/src/detail/liveliness_utils.cpp`` @ 3411fdec149fe0c932f24d4d79ef908eb81d7482
  (``KeyexprIndex``, ``qos_to_keyexpr``, ``mangle_name``) and ``qos.cpp`` @
  1322545421bb9f937c9e91bb0d1edceb2d52186f (the defaults a QoS chunk leaves out).
- ``rmw_zenoh_cpp/src/detail/attachment_helpers.cpp`` @ 534747dca92adf15e1b1b975123037ca278db5ba
  (``serialize_to_zbytes``: int64, int64, std::array<uint8_t, 16>), serialised as
  eclipse-zenoh/zenoh-cpp ``include/zenoh/api/ext/serialization.hxx`` @
  02ef3c1cfdf4eb2b8a104b26dbecbb10ef4b089e does (a std::array is a sequence: its length
  first); zenoh-python's own ``zenoh.ext.z_serialize`` is that serializer.
"""

from __future__ import annotations

import struct

import pytest
import zenoh.ext
from zenoh_ros2_sdk.attachment import Attachment as SdkAttachment

from service.ros2 import wire
from service.ros2.types import dds_type_name

CHATTER_HASH = "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"
ADD_TWO_INTS_HASH = "RIHS01_e118de6bf5eeb66a2491b5bda11202e7b68f198d6f67922cf30364858239c81a"


def test_topic_keys_are_the_design_docs_examples() -> None:
    string = dds_type_name("std_msgs/msg/String")
    assert wire.topic_key(0, "/chatter", string, CHATTER_HASH) == (
        f"0/chatter/std_msgs::msg::dds_::String_/{CHATTER_HASH}"
    )
    assert wire.topic_key(0, wire.fully_qualified("/robot1", "chatter"), string, CHATTER_HASH) == (
        f"0/robot1/chatter/std_msgs::msg::dds_::String_/{CHATTER_HASH}"
    )
    add = dds_type_name("example_interfaces/srv/msg/AddTwoInts")
    assert wire.topic_key(2, "/add_two_ints", add, ADD_TWO_INTS_HASH) == (
        f"2/add_two_ints/example_interfaces::srv::dds_::AddTwoInts_/{ADD_TWO_INTS_HASH}"
    )


def test_tokens_are_the_design_docs_examples() -> None:
    listener = wire.NodeToken(2, "aac3178e146ba6f1fc6e6a4085e77f21", 0, "/", "listener")
    assert listener.key() == "@ros2_lv/2/aac3178e146ba6f1fc6e6a4085e77f21/0/0/NN/%/%/listener"
    subscription = wire.EndpointToken(
        listener,
        10,
        wire.EntityKind.SUBSCRIPTION,
        "/chatter",
        "std_msgs::msg::dds_::String_",
        CHATTER_HASH,
        wire.Qos(depth=10),
    )
    assert subscription.key() == (
        "@ros2_lv/2/aac3178e146ba6f1fc6e6a4085e77f21/0/10/MS/%/%/listener/%chatter/"
        f"std_msgs::msg::dds_::String_/{CHATTER_HASH}/::,10:,:,:,,"
    )
    talker = wire.NodeToken(2, "8b20917502ee955ac4476e0266340d5c", 0, "/", "talker")
    publisher = wire.EndpointToken(
        talker, 10, wire.EntityKind.PUBLISHER, "/chatter",
        "std_msgs::msg::dds_::String_", CHATTER_HASH, wire.Qos(depth=7),
    )  # fmt: skip
    assert publisher.key() == (
        "@ros2_lv/2/8b20917502ee955ac4476e0266340d5c/0/10/MP/%/%/talker/%chatter/"
        f"std_msgs::msg::dds_::String_/{CHATTER_HASH}/::,7:,:,:,,"
    )
    server = wire.NodeToken(2, "f9980ee0495eaafb3e38f0d19e2eae12", 0, "/", "add_two_ints_server")
    service = wire.EndpointToken(
        server, 10, wire.EntityKind.SERVICE, "/add_two_ints",
        "example_interfaces::srv::dds_::AddTwoInts_", ADD_TWO_INTS_HASH, wire.SERVICE_QOS,
    )  # fmt: skip
    assert service.key() == (
        "@ros2_lv/2/f9980ee0495eaafb3e38f0d19e2eae12/0/10/SS/%/%/add_two_ints_server/"
        f"%add_two_ints/example_interfaces::srv::dds_::AddTwoInts_/{ADD_TWO_INTS_HASH}/"
        "::,10:,:,:,,"
    )


def test_a_namespace_and_an_enclave_are_mangled_whole() -> None:
    node = wire.NodeToken(0, "ab", 3, "/robot1/base", "cpgm_planner", enclave="/secure")
    assert node.key() == "@ros2_lv/0/ab/3/3/NN/%secure/%robot1%base/cpgm_planner"


@pytest.mark.parametrize(
    ("qos", "chunk"),
    [
        # qos_to_keyexpr: values equal to qos.cpp's defaults (reliable, volatile,
        # keep last 42, infinite durations, automatic liveliness) are left empty.
        (wire.Qos(), "::,:,:,:,,"),
        (wire.Qos(depth=10), "::,10:,:,:,,"),
        (wire.Qos(reliability=wire.Reliability.BEST_EFFORT, depth=5), "2::,5:,:,:,,"),
        (wire.Qos(durability=wire.Durability.TRANSIENT_LOCAL, depth=1), ":1:,1:,:,:,,"),
        (wire.Qos(history=wire.History.KEEP_ALL, depth=42), "::2,:,:,:,,"),
    ],
)
def test_qos_chunks(qos: wire.Qos, chunk: str) -> None:
    assert qos.encode() == chunk
    # six ':'-separated parts, the history, deadline, lifespan and liveliness ones
    # themselves ','-separated in 2, 2, 2 and 3 (keyexpr_to_qos's checks).
    parts = chunk.split(":")
    assert [len(part.split(",")) for part in parts] == [1, 1, 2, 2, 2, 3]


def test_the_attachment_is_33_bytes_in_the_design_docs_order() -> None:
    gid = bytes(range(100, 116))
    encoded = wire.Attachment(7, 1_700_000_000_123_456_789, gid).encode()
    assert len(encoded) == 33
    assert encoded[:8] == struct.pack("<q", 7)
    assert encoded[8:16] == struct.pack("<q", 1_700_000_000_123_456_789)
    assert encoded[16] == 16
    assert encoded[17:] == gid


def test_the_attachment_is_what_zenoh_ext_serializes() -> None:
    gid = bytes(range(16))
    expected = zenoh.ext.z_serialize((zenoh.ext.Int64(42), zenoh.ext.Int64(-5), gid)).to_bytes()
    assert wire.Attachment(42, -5, gid).encode() == expected


def test_the_attachment_is_what_the_sdk_writes_and_reads() -> None:
    gid = bytes(range(16, 32))
    ours = wire.Attachment(3, 123_456_789, gid)
    theirs = SdkAttachment(sequence_id=3, timestamp_ns=123_456_789, gid=gid)
    assert ours.encode() == theirs.to_bytes()
    assert wire.Attachment.decode(SdkAttachment(9, 8, gid).to_bytes()) == wire.Attachment(9, 8, gid)


@pytest.mark.parametrize(
    "raw",
    [
        None,
        b"",
        b"\x00" * 32,
        b"\x00" * 34,
        struct.pack("<qqB", 1, 2, 15) + bytes(16),  # a GID length that is not 16
        # the string-keyed layout of older rmw_zenoh builds
        zenoh.ext.z_serialize(("sequence_number", zenoh.ext.Int64(1))).to_bytes(),
    ],
)
def test_other_attachments_are_refused_with_a_reason(raw: bytes | None) -> None:
    with pytest.raises(wire.MalformedAttachment, match="attachment"):
        wire.Attachment.decode(raw)
