"""The ROS 2 node: Nav2's planner server, spoken in rmw_zenoh on a zenoh session.

==========================================  =====  =========================================
name (under the node's namespace)           kind   type
==========================================  =====  =========================================
``compute_path_to_pose/_action/send_goal``  SS     ``nav2_msgs/action/ComputePathToPose_SendGoal``
``compute_path_to_pose/_action/cancel_goal`` SS    ``action_msgs/srv/CancelGoal``
``compute_path_to_pose/_action/get_result`` SS     ``nav2_msgs/action/ComputePathToPose_GetResult``
``compute_path_to_pose/_action/feedback``   MP     ``..._FeedbackMessage`` (never sent: empty)
``compute_path_to_pose/_action/status``     MP     ``action_msgs/msg/GoalStatusArray`` (latched)
``compute_path_through_poses/_action/...``  the same five for ``ComputePathThroughPoses``
``is_path_valid``                           SS     ``nav2_msgs/srv/IsPathValid``
``plan``                                    MP     ``nav_msgs/msg/Path``
``map``                                     MS     ``nav_msgs/msg/OccupancyGrid`` (latched)
``map_updates``                             MS     ``map_msgs/msg/OccupancyGridUpdate``
``<pose_topic>`` (``amcl_pose``)            MS     ``geometry_msgs/msg/PoseWithCovarianceStamped``
==========================================  =====  =========================================

An action is rcl_action's three services and two topics. A goal is accepted at
once (``send_goal``), planned on the worker pool by handing a ``plan``
:class:`~service.handler.Call` to :meth:`PlanningService.handle` (never on zenoh's
callback thread), and its result is kept for ``result_timeout_s``;
``get_result`` is answered when the goal ends. ``cancel_goal`` cancels the
goal's :class:`~service.cancel.CancelToken`, which stops its search.

The map is the robot's: the latest ``map`` message, with the ``map_updates``
that follow it applied, is uploaded as ``POST /maps`` would (a ``maps`` call) and
goals plan on its ``map_id``. "Latched" is rmw_zenoh's transient local: the map
and status are advanced publishers / subscribers of zenoh-ext with a cache of
one sample, so a map published before this node started still arrives.
"""

from __future__ import annotations

import base64
import collections
import dataclasses
import functools
import itertools
import json
import logging
import threading
import time
from collections.abc import Callable
from concurrent.futures import Future
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pydantic
import zenoh
import zenoh.ext

from service import models
from service.admission import Admission
from service.cancel import CancelToken
from service.errors import Overloaded, ServiceError
from service.handler import Call, Reply
from service.ros2 import wire
from service.ros2.messages import (
    duration,
    nav2_error_code,
    path_message,
    pose_point,
    rosbridge_map,
    stamp_now,
)
from service.ros2.types import MalformedMessage, ServiceTypes, dds_type_name, interfaces
from service.settings import Ros2Settings

__all__ = ["Ros2Node", "validated_profiles"]

log = logging.getLogger("cpgm.ros2")

TRANSPORT = "ros2"
"""The transport label of the node's calls in metrics and logs."""

# action_msgs/msg/GoalStatus
UNKNOWN, ACCEPTED, EXECUTING, CANCELING, SUCCEEDED, CANCELED, ABORTED = range(7)
_TERMINAL = {SUCCEEDED, CANCELED, ABORTED}
# action_msgs/srv/CancelGoal_Response
ERROR_NONE, ERROR_REJECTED, ERROR_UNKNOWN_GOAL_ID, ERROR_GOAL_TERMINATED = range(4)

_MAX_WAITERS = 16
"""get_result queries held for one goal; one more is answered with the goal's status now."""
_MAX_UPDATES = 1024
"""map_updates waiting to be applied; past it the oldest are dropped (and logged)."""
_MAX_POSE_BYTES = 4096
"""A PoseWithCovarianceStamped is ~350 bytes of CDR; a larger payload is not one."""
_PROFILE = pydantic.TypeAdapter(models.MapsRequest)
_SHUTDOWN = Overloaded("the service is shutting down", shutting_down=True)
_ACTIONS = (
    ("compute_path_to_pose", "ComputePathToPose", 200),
    ("compute_path_through_poses", "ComputePathThroughPoses", 300),
)
"""Nav2's two planner actions and the base of their result codes."""


@dataclass
class _Goal:
    """One goal of an action, from acceptance to the end of its result's life."""

    action: _Action
    goal_id: bytes
    request: Any
    accepted: Any
    """``builtin_interfaces/Time`` of acceptance."""
    cancel: CancelToken = field(default_factory=CancelToken)
    received: float = field(default_factory=time.monotonic)
    """``time.monotonic()`` at ``send_goal``: the result's ``planning_time`` counts from it."""
    status: int = ACCEPTED
    result: Any = None
    ended: float | None = None
    """``time.monotonic()`` at the end; None while running."""
    waiters: list[Callable[[Any], None]] = field(default_factory=list)
    """The get_result requests waiting for the end, as their responders."""


@dataclass(frozen=True)
class _Refused:
    """Why a goal is not planned: its Nav2 code less the action's base, and a message."""

    offset: int
    message: str


@dataclass
class _Action:
    name: str
    """``compute_path_to_pose`` or ``compute_path_through_poses``."""
    type_name: str
    error_base: int
    send_goal: ServiceTypes
    get_result: ServiceTypes
    result_type: str
    status_publisher: Any = None


class Ros2Node:
    """One ROS 2 node on ``session``, serving planning through ``service``."""

    def __init__(
        self,
        session: zenoh.Session,
        admission: Admission,
        settings: Ros2Settings,
    ) -> None:
        self.settings = settings
        self._session = session
        self._admission = admission
        key = admission.settings.api_key
        # The front end is let in by configuration: ROS 2 has no API key to send.
        self._api_key = None if key is None else key.get_secret_value()
        self._types = interfaces(settings.distro)
        self._profiles = validated_profiles(settings.planners)
        self._ids = itertools.count(1)
        self.node = wire.NodeToken(
            settings.domain_id, str(session.zid()), 0, settings.namespace, settings.node_name
        )
        self.endpoints: list[wire.EndpointToken] = []
        self._declared: list[Any] = []  # tokens, queryables, publishers, subscribers
        self._lock = threading.Lock()
        self._goals: dict[bytes, _Goal] = {}
        self._closed = False
        self._pose: Any = None
        # The map worker's inbox: ("map" | "update", payload) in arrival order.
        self._inbox: collections.deque[tuple[str, bytes]] = collections.deque()
        self._inbox_ready = threading.Condition()
        self._frame: str | None = None
        """The frame of the map taken last; None while there is none to plan on."""
        self._map_id: str | None = None
        self._map_problem = "no map has arrived on the map topic yet"
        self._map_version = 0
        self._worker: threading.Thread | None = None
        self._plan_publisher: Any = None
        self._plan_gid = b""
        self._sequence = itertools.count(1)

    # ------------------------------------------------------------ life cycle
    def start(self) -> None:
        """Declare the node, its endpoints and their liveliness tokens."""
        session = self._session
        self._declared.append(session.liveliness().declare_token(self.node.key()))
        for name, short, error_base in _ACTIONS:
            self._declare_action(name, f"nav2_msgs/action/{short}", error_base)
        valid = self._types.service("nav2_msgs/srv/IsPathValid")
        self._serve("is_path_valid", valid, self._is_path_valid)
        plan = self._endpoint(wire.EntityKind.PUBLISHER, "plan", "nav_msgs/msg/Path", wire.PLAN_QOS)
        self._plan_publisher = session.declare_publisher(plan.topic_key())
        self._plan_gid = wire.gid_of(plan.key())
        self._declared.append(self._plan_publisher)
        self._subscribe("map", "nav_msgs/msg/OccupancyGrid", wire.LATCHED_QOS, self._on_map)
        self._subscribe(
            "map_updates", "map_msgs/msg/OccupancyGridUpdate", wire.TOPIC_QOS, self._on_map_update
        )
        self._subscribe(
            self.settings.pose_topic,
            "geometry_msgs/msg/PoseWithCovarianceStamped",
            wire.LATCHED_QOS,
            self._on_pose,
        )
        self._worker = threading.Thread(target=self._map_loop, name="cpgm-ros2-map", daemon=True)
        self._worker.start()
        log.info(
            "ros2 node started",
            extra={"node": self.node.key(), "distro": self.settings.distro},
        )

    def close(self) -> None:
        """Cancel running goals, stop the map worker; closing the session undeclares the rest."""
        with self._lock:
            self._closed = True
            goals = list(self._goals.values())
        for goal in goals:
            goal.cancel.cancel()
        with self._inbox_ready:
            self._inbox_ready.notify_all()
        if self._worker is not None:
            self._worker.join(timeout=5.0)

    @property
    def map_id(self) -> str | None:
        """The ``map_id`` goals plan on now (None until a map has been uploaded)."""
        return self._map_id

    @property
    def map_version(self) -> int:
        """How many map uploads have succeeded (a test waits for the next one)."""
        return self._map_version

    # ------------------------------------------------------------ endpoints
    def _endpoint(
        self, kind: wire.EntityKind, name: str, type_name: str, qos: wire.Qos
    ) -> wire.EndpointToken:
        token = wire.EndpointToken(
            self.node,
            next(self._ids),
            kind,
            wire.fully_qualified(self.settings.namespace, name),
            dds_type_name(type_name),
            self._types.type_hash(type_name),
            qos,
        )
        self._declared.append(self._session.liveliness().declare_token(token.key()))
        self.endpoints.append(token)
        return token

    def _declare_action(self, name: str, type_name: str, error_base: int) -> None:
        types = self._types.actions[type_name]
        action = _Action(
            name,
            type_name,
            error_base,
            ServiceTypes(types.send_goal, types.send_goal_request, types.send_goal_response),
            ServiceTypes(types.get_result, types.get_result_request, types.get_result_response),
            types.result,
        )
        prefix = f"{name}/_action"
        self._serve(f"{prefix}/send_goal", action.send_goal, self._send_goal, action)
        self._serve(
            f"{prefix}/cancel_goal",
            self._types.service("action_msgs/srv/CancelGoal"),
            self._cancel_goal,
            action,
        )
        self._serve(f"{prefix}/get_result", action.get_result, self._get_result, action)
        feedback = self._endpoint(
            wire.EntityKind.PUBLISHER, f"{prefix}/feedback", types.feedback_message, wire.TOPIC_QOS
        )
        self._declared.append(self._session.declare_publisher(feedback.topic_key()))
        status = self._endpoint(
            wire.EntityKind.PUBLISHER,
            f"{prefix}/status",
            "action_msgs/msg/GoalStatusArray",
            wire.LATCHED_QOS,
        )
        action.status_publisher = _LatchedPublisher(self._session, status)
        self._declared.append(action.status_publisher)

    def _serve(
        self,
        name: str,
        types: ServiceTypes,
        handler: Callable[..., Any],
        *args: Any,
    ) -> None:
        """A service: a complete queryable on its key, and its SS token.

        ``handler(request, respond, *args)`` answers by calling ``respond(message)``,
        now or later (from any thread).
        """
        token = self._endpoint(wire.EntityKind.SERVICE, name, types.service, wire.SERVICE_QOS)
        key = token.topic_key()
        limit = self._admission.settings.max_body_bytes

        def on_query(query: zenoh.Query) -> None:
            try:
                attachment = wire.Attachment.decode(
                    None if query.attachment is None else query.attachment.to_bytes()
                )
                payload = query.payload
                if payload is None:
                    raise MalformedMessage(f"a {name} request has no payload")
                if len(payload) > limit:
                    raise MalformedMessage(
                        f"a {name} request of {len(payload)} bytes is over CPGM_MAX_BODY_BYTES "
                        f"({limit})"
                    )
                request = self._types.decode(payload.to_bytes(), types.request)
            except (wire.MalformedAttachment, MalformedMessage) as exc:
                log.warning("ros2: refused a request", extra={"service": name, "error": str(exc)})
                with query:
                    query.reply_err(str(exc))
                return

            def respond(message: Any) -> None:
                self._respond(query, key, message, types.response, attachment)

            try:
                handler(request, respond, *args)
            except Exception:
                log.exception("ros2: a service handler failed", extra={"service": name})
                with query:
                    query.reply_err(f"the {name} request could not be handled (see the log)")

        self._declared.append(self._session.declare_queryable(key, on_query, complete=True))

    def _respond(
        self,
        query: zenoh.Query,
        key: str,
        message: Any,
        type_name: str,
        request: wire.Attachment,
    ) -> None:
        """Reply with ``message``: the request's sequence number and GID, a new timestamp."""
        attachment = wire.Attachment.now(request.sequence_number, request.gid).encode()
        payload = self._types.encode(message, type_name)
        with query:
            try:
                query.reply(key, payload, attachment=attachment)
            except zenoh.ZError:
                log.warning("ros2: could not reply (client gone?)", exc_info=True)

    def _subscribe(
        self, name: str, type_name: str, qos: wire.Qos, on_payload: Callable[[bytes], None]
    ) -> None:
        token = self._endpoint(wire.EntityKind.SUBSCRIPTION, name, type_name, qos)

        def on_sample(sample: zenoh.Sample) -> None:
            try:
                on_payload(sample.payload.to_bytes())
            except Exception:
                log.exception("ros2: a message could not be taken", extra={"topic": name})

        if qos.durability == wire.Durability.TRANSIENT_LOCAL:
            # rmw_zenoh's transient-local subscription: an advanced subscriber that
            # queries the caches of the publishers it detects, late ones included.
            subscriber: Any = zenoh.ext.declare_advanced_subscriber(
                self._session,
                token.topic_key(),
                on_sample,
                history=zenoh.ext.HistoryConfig(detect_late_publishers=True, max_samples=qos.depth),
                recovery=zenoh.ext.RecoveryConfig(periodic_queries=None, heartbeat=True),
                subscriber_detection=True,
            )
        else:
            subscriber = self._session.declare_subscriber(token.topic_key(), on_sample)
        self._declared.append(subscriber)

    # --------------------------------------------------------------- actions
    def _send_goal(self, request: Any, respond: Callable[[Any], None], action: _Action) -> None:
        goal_id = bytes(np.asarray(request.goal_id.uuid, dtype=np.uint8))
        stamp = stamp_now(self._types)
        accepted = False
        goal = _Goal(action, goal_id, request.goal, stamp)
        with self._lock:
            self._prune()
            room = len(self._goals) < self.settings.max_goals
            if room and not self._closed and goal_id not in self._goals:
                self._goals[goal_id] = goal
                accepted = True
        if accepted:
            try:
                self._submit(goal)
            except Overloaded:
                with self._lock:
                    del self._goals[goal_id]
                accepted = False
        if not accepted:
            log.warning("ros2: goal rejected", extra={"action": action.name, "goal": goal_id.hex()})
        respond(self._types.new(action.send_goal.response, accepted=accepted, stamp=stamp))
        self._publish_status(action)

    def _get_result(self, request: Any, respond: Callable[[Any], None], action: _Action) -> None:
        goal_id = bytes(np.asarray(request.goal_id.uuid, dtype=np.uint8))
        with self._lock:
            self._prune()
            goal = self._goals.get(goal_id)
            running = goal is not None and goal.action is action and goal.ended is None
            if running and goal is not None and len(goal.waiters) < _MAX_WAITERS:
                goal.waiters.append(respond)
                return
            status = UNKNOWN if goal is None or goal.action is not action else goal.status
            result = None if goal is None else goal.result
        respond(self._result_response(action, status, result))

    def _result_response(self, action: _Action, status: int, result: Any) -> Any:
        if result is None:
            result = self._result(action, 0, "", None, 0.0, "map")
        return self._types.new(action.get_result.response, status=status, result=result)

    def _result(
        self,
        action: _Action,
        error_code: int,
        error_msg: str,
        ros_path: dict[str, Any] | None,
        seconds: float,
        frame_id: str,
    ) -> Any:
        return self._types.new(
            action.result_type,
            path=path_message(self._types, ros_path, frame_id),
            planning_time=duration(self._types, seconds),
            error_code=error_code,
            error_msg=error_msg,
        )

    def _cancel_goal(self, request: Any, respond: Callable[[Any], None], action: _Action) -> None:
        info = request.goal_info
        goal_id = bytes(np.asarray(info.goal_id.uuid, dtype=np.uint8))
        before = (int(info.stamp.sec), int(info.stamp.nanosec))
        any_id, any_time = not any(goal_id), before == (0, 0)
        canceling = []
        with self._lock:
            chosen = [
                goal
                for goal in self._goals.values()
                if goal.action is action
                and (
                    (not any_id and goal.goal_id == goal_id)
                    or (any_id and any_time)
                    or (not any_time and (goal.accepted.sec, goal.accepted.nanosec) <= before)
                )
            ]
            for goal in chosen:
                if goal.status in (ACCEPTED, EXECUTING):
                    goal.status = CANCELING
                    canceling.append(goal)
        for goal in canceling:
            goal.cancel.cancel()
        if canceling:
            code = ERROR_NONE
        elif not any_id and not chosen:
            code = ERROR_UNKNOWN_GOAL_ID
        elif chosen:
            code = ERROR_GOAL_TERMINATED
        else:
            code = ERROR_REJECTED
        goals = [self._goal_info(goal) for goal in canceling]
        respond(
            self._types.new(
                self._types.service("action_msgs/srv/CancelGoal").response,
                return_code=code,
                goals_canceling=goals,
            )
        )
        if canceling:
            self._publish_status(action)

    def _goal_info(self, goal: _Goal) -> Any:
        return self._types.new(
            "action_msgs/msg/GoalInfo",
            goal_id=self._types.new(
                "unique_identifier_msgs/msg/UUID", uuid=np.frombuffer(goal.goal_id, np.uint8).copy()
            ),
            stamp=goal.accepted,
        )

    def _publish_status(self, action: _Action) -> None:
        with self._lock:
            statuses = [
                self._types.new(
                    "action_msgs/msg/GoalStatus",
                    goal_info=self._goal_info(goal),
                    status=goal.status,
                )
                for goal in self._goals.values()
                if goal.action is action
            ]
        message = self._types.new("action_msgs/msg/GoalStatusArray", status_list=statuses)
        action.status_publisher.put(self._types.encode(message, "action_msgs/msg/GoalStatusArray"))

    def _prune(self) -> None:
        """Forget results older than ``result_timeout_s`` (lock held)."""
        now = time.monotonic()
        expired = [
            key
            for key, goal in self._goals.items()
            if goal.ended is not None and now - goal.ended > self.settings.result_timeout_s
        ]
        for key in expired:
            del self._goals[key]

    # ---------------------------------------------------------------- planning
    def _submit(self, goal: _Goal) -> None:
        """Hand the goal's ``plan`` call to a worker; the goal ends when it is answered.

        Raises :class:`Overloaded` when the pool is full (the goal is then rejected).
        """
        body = self._plan_body(goal)
        if isinstance(body, _Refused):
            self._end(goal, ABORTED, goal.action.error_base + body.offset, body.message, None)
            return
        payload = json.dumps(body).encode()
        call = self._admission.begin(
            "plan", TRANSPORT, request_id=goal.goal_id.hex(), api_key=self._api_key
        )
        call = dataclasses.replace(call, cancel=goal.cancel)
        try:
            answer = self._admission.admit(call, len(payload), lambda: payload)
        except Overloaded:
            raise  # the caller rejects the goal
        except ServiceError as exc:  # a body over CPGM_MAX_BODY_BYTES: too many poses
            self._finish(goal, self._admission.refuse(exc, call))
            return
        with self._lock:
            if goal.status == ACCEPTED:
                goal.status = EXECUTING
        answer.add_done_callback(functools.partial(self._answered, goal, call))

    def _answered(self, goal: _Goal, call: Call, answer: Future[Reply]) -> None:
        if answer.cancelled():  # dropped from the queue by a shutdown
            shutdown = Overloaded("the service is shutting down", shutting_down=True)
            self._finish(goal, self._admission.refuse(shutdown, call))
            return
        self._finish(goal, answer.result())

    def _finish(self, goal: _Goal, reply: Reply) -> None:
        base = goal.action.error_base
        try:
            if reply.error is None:
                self._end(goal, SUCCEEDED, 0, "", json.loads(reply.body).get("ros_path"))
            elif goal.cancel.cancelled:
                self._end(goal, CANCELED, 0, "the goal was canceled: its search was stopped", None)
            else:
                code = nav2_error_code(base, reply.error.code)
                self._end(goal, ABORTED, code, reply.error.message, None)
        except Exception:
            # A bug here must still end the goal, or its get_result would wait for ever.
            log.exception("ros2: a goal could not be ended", extra={"goal": goal.goal_id.hex()})
            self._end(goal, ABORTED, base, "internal error", None)

    def _end(
        self, goal: _Goal, status: int, code: int, message: str, ros_path: dict[str, Any] | None
    ) -> None:
        """Record the goal's result, publish it (plan, status), answer its get_result waiters."""
        action = goal.action
        frame = self._frame or "map"
        seconds = time.monotonic() - goal.received
        result = self._result(action, code, message, ros_path, seconds, frame)
        if status == SUCCEEDED:
            self._publish_plan(result.path)
        with self._lock:
            goal.status, goal.result, goal.ended = status, result, time.monotonic()
            waiters, goal.waiters = goal.waiters, []
        self._publish_status(action)
        response = self._result_response(action, status, result)
        for respond in waiters:
            respond(response)

    def _plan_body(self, goal: _Goal) -> dict[str, Any] | _Refused:
        """The ``plan`` body of a goal, or why it cannot be planned."""
        request = goal.request
        planner_id = request.planner_id
        if planner_id and planner_id not in self._profiles:
            known = ", ".join(sorted(self._profiles))
            return _Refused(1, f"no planner {planner_id!r} here (CPGM_ROS2_PLANNERS: {known})")
        profile = self._profiles[planner_id] if planner_id else next(iter(self._profiles.values()))
        frame = self._frame
        if frame is None:
            return _Refused(0, self._map_problem)
        poses = self._goal_poses(goal, frame)
        if isinstance(poses, _Refused):
            return poses
        if request.use_start:
            start = request.start.pose
        elif self._pose is not None:
            start = self._pose
        else:
            return _Refused(2, (
                f"use_start is false and no pose has arrived on {self.settings.pose_topic!r}: "
                "publish the robot's pose there or send use_start = true"
            ))  # fmt: skip
        return {
            **profile,
            "map_name": self.settings.map_name,
            "start": pose_point(start),
            "goal": pose_point(poses[-1].pose),
            "via": [pose_point(stamped.pose) for stamped in poses[:-1]],
            "ros_path": {"frame_id": frame},
        }

    @staticmethod
    def _goal_poses(goal: _Goal, map_frame: str) -> list[Any] | _Refused:
        """The goal's poses in order (via poses, then the goal), all in the map's frame."""
        request = goal.request
        if goal.action.error_base == 300:  # Jazzy: PoseStamped[]; Kilted: nav_msgs/Goals
            poses = list(getattr(request.goals, "goals", request.goals))
            if not poses:
                return _Refused(9, "the goal has no poses to plan through")
        else:
            poses = [request.goal]
        for stamped in poses:
            frame = stamped.header.frame_id
            if frame and frame != map_frame:
                return _Refused(2, (
                    f"a goal pose is in frame {frame!r}, the map in {map_frame!r}: "
                    "this planner does not transform between frames"
                ))  # fmt: skip
        return poses

    def _publish_plan(self, path: Any) -> None:
        attachment = wire.Attachment.now(next(self._sequence), self._plan_gid).encode()
        self._plan_publisher.put(
            self._types.encode(path, "nav_msgs/msg/Path"), attachment=attachment
        )

    # ----------------------------------------------------------- is_path_valid
    def _is_path_valid(self, request: Any, respond: Callable[[Any], None]) -> None:
        """The path validation of ``POST /paths/validate``, on the named map, on a worker.

        As Nav2's: an empty path is invalid; a pose is invalid outside the map or in
        the CPGM's fatal or obstacle zone (Nav2: lethal or inscribed), and, when
        ``max_cost`` is below 253, where its collision probability exceeds
        ``max_cost / 253`` (Nav2: a cost at or above ``max_cost``).
        """
        response_type = self._types.service("nav2_msgs/srv/IsPathValid").response

        def answer(valid: bool, invalid: list[int]) -> None:
            indices = np.asarray(invalid, dtype=np.int32)
            respond(self._types.new(response_type, is_valid=valid, invalid_pose_indices=indices))

        poses = request.path.poses
        if not poses or self._frame is None:
            answer(False, [])
            return
        profile = next(iter(self._profiles.values()))
        body: dict[str, Any] = {
            "map_name": self.settings.map_name,
            "robot": profile["robot"],
            "cpgm": profile.get("cpgm", {}),
            "path": {"poses": [{"x": p.pose.position.x, "y": p.pose.position.y} for p in poses]},
        }
        max_cost = int(getattr(request, "max_cost", 254))
        if max_cost < 253:
            body["max_probability"] = max_cost / 253
        payload = json.dumps(body).encode()
        call = self._admission.begin("path_validate", TRANSPORT, api_key=self._api_key)

        def validated(future: Future[Reply]) -> None:
            reply = (
                self._admission.refuse(_SHUTDOWN, call) if future.cancelled() else future.result()
            )
            if reply.error is not None:
                log.warning(
                    "ros2: a path could not be validated", extra={"error": reply.error.message}
                )
                answer(False, [])
                return
            result = json.loads(reply.body)
            answer(bool(result["valid"]), list(result["invalid_indices"]))

        try:
            self._admission.admit(call, len(payload), lambda: payload).add_done_callback(validated)
        except ServiceError as exc:
            log.warning("ros2: a path could not be validated", extra={"error": str(exc)})
            answer(False, [])

    # --------------------------------------------------------------- the map
    def _on_map(self, payload: bytes) -> None:
        with self._inbox_ready:
            # A new map supersedes everything queued before it.
            self._inbox.clear()
            self._inbox.append(("map", payload))
            self._inbox_ready.notify()

    def _on_map_update(self, payload: bytes) -> None:
        with self._inbox_ready:
            if len(self._inbox) >= _MAX_UPDATES:
                self._inbox.popleft()
                log.warning("ros2: map_updates arrive faster than they are applied; dropped one")
            self._inbox.append(("update", payload))
            self._inbox_ready.notify()

    def _on_pose(self, payload: bytes) -> None:
        if len(payload) > _MAX_POSE_BYTES:
            raise MalformedMessage(f"a pose of {len(payload)} bytes is not a pose")
        message = self._types.decode(payload, "geometry_msgs/msg/PoseWithCovarianceStamped")
        self._pose = message.pose.pose

    def _map_loop(self) -> None:
        """Take the map and its updates in order: a new version of the named map per batch."""
        while True:
            with self._inbox_ready:
                while not self._inbox and not self._closed:
                    self._inbox_ready.wait()
                if self._closed:
                    return
                batch = list(self._inbox)
                self._inbox.clear()
            message, patches = None, []
            for kind, payload in batch:  # a map, if any, is first: it cleared the inbox
                try:
                    if kind == "map":
                        message = self._take_map(payload)
                    else:
                        patches.append(self._take_update(payload))
                except Exception as exc:
                    log.warning(
                        "ros2: map message refused", extra={"kind": kind, "error": str(exc)}
                    )
            try:
                if message is not None:
                    self._put(message)
                limit = self._admission.settings.max_patches
                for first in range(0, len(patches), limit):
                    self._patch(patches[first : first + limit])
            except Exception:  # a bug here must not end the robot's map source for good
                log.exception("ros2: a map message failed; the next one is taken as usual")

    def _check_size(self, kind: str, payload: bytes) -> None:
        limit = self._admission.settings.max_body_bytes
        if len(payload) > limit:
            raise MalformedMessage(
                f"a {kind} message of {len(payload)} bytes is over CPGM_MAX_BODY_BYTES ({limit})"
            )

    def _take_map(self, payload: bytes) -> Any:
        """The ``OccupancyGrid`` in ``payload``; None when it is over ``CPGM_MAX_CELLS``."""
        self._check_size("map", payload)
        message = self._types.decode(payload, "nav_msgs/msg/OccupancyGrid")
        info = message.info
        cells = int(info.width) * int(info.height)
        max_cells = self._admission.settings.max_cells
        if cells > max_cells:
            self._frame, self._map_id = None, None
            self._map_problem = (
                f"the map on the map topic has {info.width} x {info.height} = {cells} cells, "
                f"over CPGM_MAX_CELLS ({max_cells}): it was not taken"
            )
            log.warning("ros2: map refused", extra={"error": self._map_problem})
            return None
        if len(message.data) != cells or cells == 0:
            raise MalformedMessage(
                f"a {info.width} x {info.height} map with {len(message.data)} values"
            )
        return message

    def _take_update(self, payload: bytes) -> dict[str, Any]:
        """The ``OccupancyGridUpdate`` in ``payload``: a patch of ``POST /maps/{name}/updates``."""
        self._check_size("map_updates", payload)
        update = self._types.decode(payload, "map_msgs/msg/OccupancyGridUpdate")
        return {
            "x": int(update.x),
            "y": int(update.y),
            "width": int(update.width),
            "height": int(update.height),
            "data": base64.b64encode(np.asarray(update.data, np.int8).tobytes()).decode(),
        }

    def _put(self, message: Any) -> None:
        """The map as the named map's next version (``POST /maps`` with its ``name``), its
        CPGM built for the first planner profile's robot."""
        profile = next(iter(self._profiles.values()))
        body = {
            "name": self.settings.map_name,
            "map": rosbridge_map(message),
            "robot": profile["robot"],
            "cpgm": profile.get("cpgm", {}),
        }
        reply = self._admit_and_wait(self._call("maps"), json.dumps(body).encode())
        if reply.error is None:
            self._taken(json.loads(reply.body), message.header.frame_id or "map")
        else:
            self._frame, self._map_id = None, None
            self._map_problem = f"the robot's map could not be taken: {reply.error.message}"
            log.warning("ros2: map upload failed", extra={"error": reply.error.message})

    def _patch(self, patches: list[dict[str, Any]]) -> None:
        """``map_updates`` as the named map's next version (``POST /maps/{name}/updates``)."""
        if self._frame is None:
            return  # no map to update: the next map message replaces it anyway
        call = self._call("map_update", path={"name": self.settings.map_name})
        reply = self._admit_and_wait(call, json.dumps({"patches": patches}).encode())
        if reply.error is None:
            self._taken(json.loads(reply.body), self._frame)
        else:
            log.warning("ros2: map_updates refused", extra={"error": reply.error.message})

    def _taken(self, answer: dict[str, Any], frame: str) -> None:
        self._frame, self._map_id = frame, answer["map_id"]
        self._map_version += 1
        log.info(
            "ros2: map taken",
            extra={
                "map_id": self._map_id,
                "map_name": self.settings.map_name,
                "version": answer.get("version"),
            },
        )

    def _call(self, route: str, path: dict[str, str] | None = None) -> Call:
        return self._admission.begin(route, TRANSPORT, api_key=self._api_key, path=path)

    def _admit_and_wait(self, call: Call, payload: bytes) -> Reply:
        """The reply to ``call``, waiting for room in the pool as long as it is full."""
        delay = 0.05
        while True:
            try:
                return self._admission.admit(call, len(payload), lambda: payload).result()
            except Overloaded as exc:
                if self._closed or exc.details.get("shutting_down"):
                    return self._admission.refuse(exc, call)
                time.sleep(delay)
                delay = min(delay * 2, 1.0)
            except ServiceError as exc:
                return self._admission.refuse(exc, call)


class _LatchedPublisher:
    """rmw_zenoh's transient-local publisher: an advanced publisher caching the last sample."""

    def __init__(self, session: zenoh.Session, token: wire.EndpointToken) -> None:
        self._publisher = zenoh.ext.declare_advanced_publisher(
            session,
            token.topic_key(),
            cache=zenoh.ext.CacheConfig(max_samples=token.qos.depth),
            sample_miss_detection=zenoh.ext.MissDetectionConfig(
                heartbeat=None, sporadic_heartbeat=1.0
            ),
            publisher_detection=True,
        )
        self._gid = wire.gid_of(token.key())
        self._sequence = itertools.count(1)
        self._lock = threading.Lock()

    def put(self, payload: bytes) -> None:
        with self._lock:
            attachment = wire.Attachment.now(next(self._sequence), self._gid).encode()
            self._publisher.put(payload, attachment=attachment)


def validated_profiles(planners: dict[str, dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """``CPGM_ROS2_PLANNERS`` checked against POST /maps' robot, cpgm and planner models."""
    if not planners:
        raise ValueError("CPGM_ROS2_PLANNERS is empty: name at least one planner_id")
    profiles = {}
    for planner_id, profile in planners.items():
        unknown = set(profile) - {"robot", "cpgm", "planner"}
        if unknown or "robot" not in profile:
            raise ValueError(
                f"CPGM_ROS2_PLANNERS[{planner_id!r}] takes robot (required), cpgm and planner; "
                f"got {sorted(profile)}"
            )
        try:
            _PROFILE.validate_python({"map_id": "0" * 64, **profile})
        except pydantic.ValidationError as exc:
            raise ValueError(f"CPGM_ROS2_PLANNERS[{planner_id!r}] is not valid: {exc}") from None
        profiles[planner_id] = dict(profile)
    return profiles
