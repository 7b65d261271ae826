"""rmw_zenoh's wire layout: key expressions, liveliness tokens, QoS strings, attachments.

What the current Jazzy and Kilted releases of rmw_zenoh send (docs/ros2.md cites
each source file and commit):

- A topic or service is the key ``<domain>/<name>/<dds type>/<type hash>``, the
  fully qualified name without its leading ``/`` (``TopicInfo`` in
  ``rmw_zenoh_cpp/src/detail/liveliness_utils.cpp``).
- An entity announces itself with a liveliness token
  ``@ros2_lv/<domain>/<zid>/<nid>/<id>/<kind>/<enclave>/<namespace>/<node>``,
  followed for an endpoint by ``/<name>/<dds type>/<type hash>/<qos>``; every
  ``/`` inside a chunk becomes ``%`` (so the root namespace is ``%``).
- The QoS chunk is ``reliability:durability:history,depth:deadline_s,deadline_ns:
  lifespan_s,lifespan_ns:liveliness,lease_s,lease_ns``, each value left empty when
  it equals rmw_zenoh's default (reliable, volatile, keep-last 42, infinite times,
  automatic liveliness): ``qos_to_keyexpr``.
- Every publication, service request and service reply carries a 33-byte
  attachment: sequence number (int64 LE), source timestamp [ns since the epoch]
  (int64 LE), the GID's length (1 byte, 16) and the 16-byte GID
  (``AttachmentData::serialize_to_zbytes`` through zenoh-cpp's
  ``ext::Serializer``, which prefixes a ``std::array`` with its length).
"""

from __future__ import annotations

import enum
import hashlib
import struct
import time
from dataclasses import dataclass

__all__ = [
    "ADMIN_SPACE",
    "GID_BYTES",
    "Attachment",
    "Durability",
    "EndpointToken",
    "EntityKind",
    "History",
    "MalformedAttachment",
    "NodeToken",
    "Qos",
    "Reliability",
    "fully_qualified",
    "gid_of",
    "mangle",
    "topic_key",
]

ADMIN_SPACE = "@ros2_lv"
GID_BYTES = 16
"""``RMW_GID_STORAGE_SIZE``."""
_ATTACHMENT = struct.Struct("<qqB")
ATTACHMENT_BYTES = _ATTACHMENT.size + GID_BYTES


class EntityKind(enum.StrEnum):
    """The entity chunk of a liveliness token."""

    NODE = "NN"
    PUBLISHER = "MP"
    SUBSCRIPTION = "MS"
    SERVICE = "SS"
    CLIENT = "SC"


class Reliability(enum.IntEnum):
    """``rmw_qos_reliability_policy_e``."""

    RELIABLE = 1
    BEST_EFFORT = 2


class Durability(enum.IntEnum):
    """``rmw_qos_durability_policy_e``."""

    TRANSIENT_LOCAL = 1
    VOLATILE = 2


class History(enum.IntEnum):
    """``rmw_qos_history_policy_e``."""

    KEEP_LAST = 1
    KEEP_ALL = 2


_INFINITE = (9_223_372_036, 854_775_807)
"""``RMW_DURATION_INFINITE`` as (s, ns)."""


@dataclass(frozen=True)
class Qos:
    """An endpoint's QoS; the defaults are rmw_zenoh's (``rmw_zenoh_cpp/src/detail/qos.cpp``)."""

    reliability: Reliability = Reliability.RELIABLE
    durability: Durability = Durability.VOLATILE
    history: History = History.KEEP_LAST
    depth: int = 42

    def encode(self) -> str:
        """The token's QoS chunk; deadline, lifespan and liveliness are always the defaults.

        >>> Qos(depth=10).encode()
        '::,10:,:,:,,'
        >>> Qos(durability=Durability.TRANSIENT_LOCAL, depth=1).encode()
        ':1:,1:,:,:,,'
        """
        default = Qos()

        def differs(value: int, other: int) -> str:
            return "" if value == other else str(int(value))

        return (
            f"{differs(self.reliability, default.reliability)}:"
            f"{differs(self.durability, default.durability)}:"
            f"{differs(self.history, default.history)},{differs(self.depth, default.depth)}:"
            ",:,:,,"
        )


SERVICE_QOS = Qos(depth=10)
"""``rmw_qos_profile_services_default`` (and rcl_action's goal, cancel and result services)."""
TOPIC_QOS = Qos(depth=10)
"""``rmw_qos_profile_default`` (rcl_action's feedback topic)."""
LATCHED_QOS = Qos(durability=Durability.TRANSIENT_LOCAL, depth=1)
"""Reliable, transient local, keep last 1: rcl_action's status topic, map_server's map,
AMCL's amcl_pose."""
PLAN_QOS = Qos(depth=1)
"""Nav2's planner server: ``create_publisher<nav_msgs::msg::Path>("plan", 1)``."""


def mangle(name: str) -> str:
    """A name as one key chunk: every ``/`` becomes ``%`` (``mangle_name``).

    >>> mangle("/robot1/map")
    '%robot1%map'
    """
    return name.replace("/", "%")


def fully_qualified(namespace: str, name: str) -> str:
    """The fully qualified ROS name of ``name`` in ``namespace`` (absolute names stay).

    >>> fully_qualified("/", "map")
    '/map'
    >>> fully_qualified("/robot1", "compute_path_to_pose/_action/send_goal")
    '/robot1/compute_path_to_pose/_action/send_goal'
    >>> fully_qualified("/robot1", "/map")
    '/map'
    """
    if name.startswith("/"):
        return name
    return f"{namespace.rstrip('/')}/{name}"


def topic_key(domain_id: int, name: str, dds_type: str, type_hash: str) -> str:
    """The key expression of a topic or service.

    >>> topic_key(0, "/chatter", "std_msgs::msg::dds_::String_", "RIHS01_df66")
    '0/chatter/std_msgs::msg::dds_::String_/RIHS01_df66'
    """
    return f"{domain_id}/{name.strip('/')}/{dds_type}/{type_hash}"


@dataclass(frozen=True)
class NodeToken:
    """A node as its liveliness token names it."""

    domain_id: int
    zid: str
    nid: int
    namespace: str
    name: str
    enclave: str = "/"

    def key(self) -> str:
        """``@ros2_lv/<domain>/<zid>/<nid>/<nid>/NN/<enclave>/<namespace>/<node>``.

        >>> NodeToken(0, "aac3", 0, "/", "listener").key()
        '@ros2_lv/0/aac3/0/0/NN/%/%/listener'
        """
        return "/".join(self._chunks(self.nid, EntityKind.NODE))

    def _chunks(self, entity_id: int, kind: EntityKind) -> list[str]:
        return [
            ADMIN_SPACE,
            str(self.domain_id),
            self.zid,
            str(self.nid),
            str(entity_id),
            kind.value,
            mangle(self.enclave),
            mangle(self.namespace),
            mangle(self.name),
        ]


@dataclass(frozen=True)
class EndpointToken:
    """A publisher, subscription, service or client of a node."""

    node: NodeToken
    entity_id: int
    kind: EntityKind
    name: str
    """The fully qualified topic or service name."""
    dds_type: str
    type_hash: str
    qos: Qos

    def key(self) -> str:
        """The token: the node's chunks, then ``<name>/<dds type>/<type hash>/<qos>``.

        >>> node = NodeToken(2, "f998", 0, "/", "add_two_ints_server")
        >>> EndpointToken(node, 10, EntityKind.SERVICE, "/add_two_ints",
        ...               "example_interfaces::srv::dds_::AddTwoInts_", "RIHS01_e118",
        ...               Qos(depth=10)).key()  # doctest: +NORMALIZE_WHITESPACE
        '@ros2_lv/2/f998/0/10/SS/%/%/add_two_ints_server/%add_two_ints/example_interfaces::srv::dds_::AddTwoInts_/RIHS01_e118/::,10:,:,:,,'
        """
        chunks = self.node._chunks(self.entity_id, self.kind)
        chunks += [mangle(self.name), mangle(self.dds_type), mangle(self.type_hash)]
        return "/".join([*chunks, self.qos.encode()])

    def topic_key(self) -> str:
        return topic_key(self.node.domain_id, self.name, self.dds_type, self.type_hash)


def gid_of(token_key: str) -> bytes:
    """A 16-byte GID for the entity of ``token_key``.

    rmw_zenoh derives it from its token too (XXH3-128 of the key expression); peers
    only compare and echo GIDs, so another 128-bit digest of the same key serves.
    """
    return hashlib.blake2b(token_key.encode(), digest_size=GID_BYTES).digest()


class MalformedAttachment(ValueError):
    """An attachment that is not rmw_zenoh's 33 bytes."""


@dataclass(frozen=True)
class Attachment:
    """The attachment of a publication, request or reply."""

    sequence_number: int
    source_timestamp_ns: int
    gid: bytes

    @classmethod
    def now(cls, sequence_number: int, gid: bytes) -> Attachment:
        return cls(sequence_number, time.time_ns(), gid)

    def encode(self) -> bytes:
        """The 33 bytes.

        >>> Attachment(1, 2, bytes(range(16))).encode().hex()
        '0100000000000000020000000000000010000102030405060708090a0b0c0d0e0f'
        """
        if len(self.gid) != GID_BYTES:
            raise ValueError(f"a GID is {GID_BYTES} bytes, not {len(self.gid)}")
        return _ATTACHMENT.pack(self.sequence_number, self.source_timestamp_ns, GID_BYTES) + bytes(
            self.gid
        )

    @classmethod
    def decode(cls, raw: bytes | None) -> Attachment:
        """The attachment in ``raw``; :class:`MalformedAttachment` when it is not one."""
        if raw is None:
            raise MalformedAttachment("no attachment (rmw_zenoh sends one with every request)")
        if len(raw) != ATTACHMENT_BYTES or raw[_ATTACHMENT.size - 1] != GID_BYTES:
            raise MalformedAttachment(
                f"an rmw_zenoh attachment is {ATTACHMENT_BYTES} bytes (sequence number, "
                f"timestamp, GID length 16, GID); got {len(raw)} bytes"
            )
        sequence, stamp, _ = _ATTACHMENT.unpack_from(raw)
        return cls(sequence, stamp, bytes(raw[_ATTACHMENT.size :]))
