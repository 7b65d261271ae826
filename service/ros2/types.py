"""ROS 2 interface types: CDR through rosbags, names and RIHS01 type hashes.

rosbags' built-in store of a distribution (``Stores.ROS2_KILTED``...) has the
common messages (std_msgs, geometry_msgs, nav_msgs, action_msgs' messages,
unique_identifier_msgs, service_msgs). What it lacks is registered here from
the ``.msg`` / ``.srv`` / ``.action`` text in ``service/ros2/interfaces/<distro>/``
(``SOURCES.md`` there names each file's upstream repository and commit).

A service ``pkg/srv/Name`` and an action ``pkg/action/Name`` are registered as
rosidl generates them (REP-2016 "type description"): ``Name_Request``,
``Name_Response``, ``Name_Event`` and the service type ``Name`` itself with its
``request_message`` / ``response_message`` / ``event_message`` fields; for an
action also ``Name_Goal`` / ``_Result`` / ``_Feedback``, the ``_SendGoal`` and
``_GetResult`` services, ``_FeedbackMessage`` and the action type. The type hash
of any of them is then the REP-2016 hash of its description (:meth:`Interfaces.type_hash`).

rosbags files a name ``pkg/srv/X`` as ``pkg/srv/msg/X``; :func:`ros_name` gives
the ROS name back, which is what hashes and DDS names are made of.
"""

from __future__ import annotations

import functools
import hashlib
import json
from dataclasses import dataclass
from itertools import starmap
from pathlib import Path
from typing import Any, Literal

from rosbags.interfaces import Nodetype
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

__all__ = [
    "INTERFACES_DIR",
    "Distro",
    "Interfaces",
    "MalformedMessage",
    "dds_type_name",
    "interfaces",
    "ros_name",
]

Distro = Literal["jazzy", "kilted"]
INTERFACES_DIR = Path(__file__).with_name("interfaces")
"""``<distro>/<package>/{msg,srv,action}/<Name>.<kind>``: the definitions rosbags lacks."""

_STORES: dict[Distro, Stores] = {"jazzy": Stores.ROS2_JAZZY, "kilted": Stores.ROS2_KILTED}

# REP-2016 field type ids (type_description_interfaces/msg/FieldType.msg); rosbags'
# own table, and the increments of an array (48), bounded (96) and unbounded (144)
# sequence of them.
_TYPE_IDS = {
    "nested": 1,
    "int8": 2,
    "uint8": 3,
    "int16": 4,
    "uint16": 5,
    "int32": 6,
    "uint32": 7,
    "int64": 8,
    "uint64": 9,
    "float32": 10,
    "float64": 11,
    "float128": 12,
    "char": 3,  # msg's char is uint8 in rosidl (rosbags hashes it as IDL char, 13)
    "bool": 15,
    "byte": 16,
    "string": 17,
    "bounded_string": 21,
}
_EMPTY_MEMBER: Any = ("structure_needs_at_least_one_member", (Nodetype.BASE, ("uint8", 0)))
_ENCAPSULATION_LE = b"\x00\x01\x00\x00"
"""CDR little-endian encapsulation header (rmw_zenoh's ``serialize_encapsulation``)."""


class MalformedMessage(ValueError):
    """A CDR payload that does not decode as its type."""


def ros_name(name: str) -> str:
    """The ROS name of a rosbags type name.

    >>> ros_name("nav2_msgs/srv/msg/IsPathValid_Request")
    'nav2_msgs/srv/IsPathValid_Request'
    """
    return name.replace("/srv/msg/", "/srv/")


def dds_type_name(name: str) -> str:
    """The type name rmw_zenoh puts in key expressions (DDS style).

    A service's request and response share one name without the suffix, as
    ``rmw_service_data.cpp`` strips ``Request_`` from the request's name.

    >>> dds_type_name("std_msgs/msg/String")
    'std_msgs::msg::dds_::String_'
    >>> dds_type_name("nav2_msgs/action/ComputePathToPose_SendGoal")
    'nav2_msgs::action::dds_::ComputePathToPose_SendGoal_'
    """
    package, kind, short = ros_name(name).split("/")
    return f"{package}::{kind}::dds_::{short}_"


@dataclass(frozen=True)
class ActionTypes:
    """The names of one action's parts (rosbags names)."""

    action: str
    goal: str
    result: str
    feedback: str
    send_goal: str
    send_goal_request: str
    send_goal_response: str
    get_result: str
    get_result_request: str
    get_result_response: str
    feedback_message: str


@dataclass(frozen=True)
class ServiceTypes:
    """The names of one service's parts (rosbags names)."""

    service: str
    request: str
    response: str


class Interfaces:
    """One distribution's types: rosbags' store plus the definitions it lacks."""

    def __init__(self, distro: Distro) -> None:
        self.distro = distro
        self.store: Typestore = get_typestore(_STORES[distro])
        self.services: dict[str, ServiceTypes] = {}
        self.actions: dict[str, ActionTypes] = {}
        root = INTERFACES_DIR / distro
        for path in sorted(root.glob("*/msg/*.msg")):
            self._register(f"{path.parts[-3]}/msg/{path.stem}", path.read_text())
        for path in sorted(root.glob("*/srv/*.srv")):
            self._register_service(f"{path.parts[-3]}/srv/{path.stem}", path.read_text())
        for path in sorted(root.glob("*/action/*.action")):
            self._register_action(f"{path.parts[-3]}/action/{path.stem}", path.read_text())

    # ----------------------------------------------------------- registration
    def _register(self, name: str, text: str) -> str:
        types = get_types_from_msg(_strip_defaults(text), name)
        self.store.register(types)
        (registered,) = types
        return registered

    def _register_service(self, name: str, text: str) -> ServiceTypes:
        request_text, response_text = _split(text, 2, name)
        request = self._register(f"{name}_Request", request_text)
        response = self._register(f"{name}_Response", response_text)
        service = self._register_service_of(name, request, response)
        self.services[name] = ServiceTypes(service, request, response)
        return self.services[name]

    def _register_service_of(self, name: str, request: str, response: str) -> str:
        event = self._register(
            f"{name}_Event",
            f"service_msgs/ServiceEventInfo info\n{request}[<=1] request\n"
            f"{response}[<=1] response\n",
        )
        return self._register(
            name,
            f"{request} request_message\n{response} response_message\n{event} event_message\n",
        )

    def _register_action(self, name: str, text: str) -> ActionTypes:
        goal_text, result_text, feedback_text = _split(text, 3, name)
        goal = self._register(f"{name}_Goal", goal_text)
        result = self._register(f"{name}_Result", result_text)
        feedback = self._register(f"{name}_Feedback", feedback_text)
        uuid = "unique_identifier_msgs/UUID goal_id\n"
        send_request = self._register(f"{name}_SendGoal_Request", f"{uuid}{goal} goal\n")
        send_response = self._register(
            f"{name}_SendGoal_Response", "bool accepted\nbuiltin_interfaces/Time stamp\n"
        )
        send_goal = self._register_service_of(f"{name}_SendGoal", send_request, send_response)
        result_request = self._register(f"{name}_GetResult_Request", uuid)
        result_response = self._register(
            f"{name}_GetResult_Response", f"int8 status\n{result} result\n"
        )
        get_result = self._register_service_of(f"{name}_GetResult", result_request, result_response)
        feedback_message = self._register(f"{name}_FeedbackMessage", f"{uuid}{feedback} feedback\n")
        action = self._register(
            name,
            f"{goal} goal\n{result} result\n{feedback} feedback\n{send_goal} send_goal_service\n"
            f"{get_result} get_result_service\n{feedback_message} feedback_message\n",
        )
        types = ActionTypes(
            action, goal, result, feedback, send_goal, send_request, send_response,
            get_result, result_request, result_response, feedback_message,
        )  # fmt: skip
        self.actions[name] = types
        return types

    # ------------------------------------------------------------------- use
    def service(self, name: str) -> ServiceTypes:
        """A registered service (``action_msgs/srv/CancelGoal``), or one of an action's."""
        found = self.services.get(name)
        if found is None:
            raise KeyError(f"no service type {name!r} is registered")
        return found

    def type_hash(self, name: str) -> str:
        """The REP-2016 hash ``RIHS01_<sha256>`` of a type (message, service or action).

        The type description is JSON of the type and every type it references
        (sorted by name), fields as ``{name, type: {type_id, capacity,
        string_capacity, nested_type_name}}``, as ``rosidl_generator_type_description``
        writes it for hashing (default values left out).
        """
        return _type_hash(self.store, name)

    def new(self, name: str, **fields: Any) -> Any:
        """A message of type ``name``."""
        return self.store.types[name](**fields)

    def encode(self, message: object, name: str) -> bytes:
        """``message`` as CDR with its little-endian encapsulation header."""
        return bytes(self.store.serialize_cdr(message, name))

    def decode(self, payload: bytes, name: str) -> Any:
        """The message of type ``name`` in ``payload``; :class:`MalformedMessage` if it is not one.

        rosbags decodes sequences with the length the payload claims, so a
        claim longer than the payload is refused first (no huge allocation).
        """
        if len(payload) < 4 or payload[:2] not in (b"\x00\x01", b"\x00\x00"):
            raise MalformedMessage(
                f"not a CDR payload: {len(payload)} bytes, encapsulation "
                f"{payload[:4].hex() or 'missing'} (expected 00010000, little-endian CDR)"
            )
        try:
            return self.store.deserialize_cdr(payload, name)
        except Exception as exc:
            raise MalformedMessage(
                f"the {len(payload)}-byte payload is not a valid {ros_name(name)} ({exc})"
            ) from None


@functools.cache
def interfaces(distro: Distro) -> Interfaces:
    """The types of ``distro``, built once per process."""
    return Interfaces(distro)


def _split(text: str, parts: int, name: str) -> list[str]:
    """The sections of a ``.srv`` (2) or ``.action`` (3) text, split at its ``---`` lines."""
    sections: list[list[str]] = [[]]
    for line in text.splitlines():
        if line.strip() == "---":
            sections.append([])
        else:
            sections[-1].append(line)
    if len(sections) != parts:
        raise ValueError(f"{name}: expected {parts} sections separated by '---'")
    return ["\n".join(lines) + "\n" for lines in sections]


def _strip_defaults(text: str) -> str:
    """``text`` without field default values (``uint8 max_cost 254``).

    Defaults matter to neither CDR nor the type hash, and rosbags' parser
    does not read them.
    """
    lines = []
    for line in text.splitlines():
        code = line.split("#", 1)[0].strip()
        words = code.split()
        if len(words) > 2 and "=" not in code:
            code = f"{words[0]} {words[1]}"
        lines.append(code)
    return "\n".join(lines) + "\n"


def _type_hash(store: Typestore, name: str) -> str:
    structs: dict[str, dict[str, Any]] = {}

    def field(field_name: str, desc: Any) -> dict[str, Any]:
        increment = capacity = string_capacity = 0
        nested = ""
        if desc[0] == Nodetype.ARRAY:
            increment, capacity = 48, desc[1][1]
            desc = desc[1][0]
        elif desc[0] == Nodetype.SEQUENCE:
            capacity = desc[1][1]
            increment = 96 if capacity else 144
            desc = desc[1][0]
        kind, rest = desc
        if kind == Nodetype.NAME:
            type_id = increment + _TYPE_IDS["nested"]
            nested = ros_name(rest)
            struct(rest)
        elif rest[0] == "string" and rest[1]:
            type_id = increment + _TYPE_IDS["bounded_string"]
            string_capacity = rest[1]
        else:
            type_id = increment + _TYPE_IDS[rest[0]]
        return {
            "name": field_name,
            "type": {
                "type_id": type_id,
                "capacity": capacity,
                "string_capacity": string_capacity,
                "nested_type_name": nested,
            },
        }

    def struct(type_name: str) -> None:
        key = ros_name(type_name)
        if key in structs:
            return
        structs[key] = {}  # a placeholder against cycles
        members = store.fielddefs[type_name][1] or [_EMPTY_MEMBER]
        structs[key] = {"type_name": key, "fields": list(starmap(field, members))}

    struct(name)
    top = ros_name(name)
    description = {
        "type_description": structs[top],
        "referenced_type_descriptions": [structs[key] for key in sorted(structs) if key != top],
    }
    return "RIHS01_" + hashlib.sha256(json.dumps(description).encode()).hexdigest()
