"""Node `peakforce_planner` (executable `planner_node`): the PlanManeuver service.

Service ``~/plan_maneuver`` (peakforce_interfaces/srv/PlanManeuver). Publishes every successful
plan on ``~/trajectory`` (trajectory_msgs/JointTrajectory), ``~/base_wrench_profile``
(peakforce_interfaces/msg/BaseWrenchProfile) and ``~/markers`` (visualization_msgs/MarkerArray),
all in the base frame. Subscribes ``/joint_states`` (an empty request start means its latest
message). Parameters: see :data:`peakforce_ros.ros.parameters.PLANNER_PARAMETERS` and
config/planner.yaml.

Threading: planning requests run in a bounded callback group (at most ``max_concurrent_plans``
at once) and the planning itself in a worker pool, so a request that overruns
``planning_timeout`` is answered TIMED_OUT on time; ``/joint_states`` has its own callback group
and the multi-threaded executor always keeps a thread for it. Every request gets a response:
project errors map to their code, anything else to INTERNAL_ERROR.
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import sys
import threading
import time

import numpy as np
from peakforce_interfaces.msg import BaseWrenchProfile
from peakforce_interfaces.srv import PlanManeuver
from rclpy.callback_groups import CallbackGroup, MutuallyExclusiveCallbackGroup
from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory
from visualization_msgs.msg import MarkerArray

from peakforce_ros.errors import InvalidStartError, PeakforceError, PlanningTimeoutError
from peakforce_ros.ros import requests, responses
from peakforce_ros.ros.error_codes import code_name
from peakforce_ros.ros.markers import plan_markers
from peakforce_ros.ros.spinning import run_node
from peakforce_ros.ros.parameters import (PLANNER_PARAMETERS, PlannerDefaults, declare_parameters, load_joint_limits,
                                         load_robot_from_node, validate_initial)

#: Extra wall time (s) granted to a worker that honours the timeout itself before the node answers TIMED_OUT.
TIMEOUT_GRACE_S = 0.05
#: CM path points drawn in RViz.
MARKER_PATH_POINTS = 200


class BoundedCallbackGroup(CallbackGroup):
    """A callback group that lets at most ``limit`` of its callbacks run at the same time.

    Requests beyond the limit stay queued in the middleware until a callback ends, so they never
    take executor threads away from other callback groups.
    """

    def __init__(self, limit: int):
        super().__init__()
        self.limit = int(limit)
        self._active = 0
        self._lock = threading.Lock()

    def can_execute(self, entity) -> bool:
        with self._lock:
            return self._active < self.limit

    def beginning_execution(self, entity) -> bool:
        with self._lock:
            if self._active >= self.limit:
                return False
            self._active += 1
            return True

    def ending_execution(self, entity) -> None:
        with self._lock:
            self._active -= 1


def _is_empty(joint_state: JointState) -> bool:
    return not joint_state.name and not joint_state.position and not joint_state.velocity


class PlannerNode(Node):
    """Thin adapter: request message -> domain objects -> plan_maneuver -> response and topics."""

    def __init__(self, context=None):
        super().__init__("peakforce_planner", context=context)
        declare_parameters(self, PLANNER_PARAMETERS)
        validate_initial(self, PLANNER_PARAMETERS)
        self.robot = load_robot_from_node(self)
        self.joint_limits = load_joint_limits(self.robot, self.get_parameter("joint_limits_file").value)
        self.base_frame = self.get_parameter("base_frame").value or self.robot.base_frame
        self.base_placement = self.robot.frame_placement(self.base_frame)  # base_frame in the root frame
        self.max_concurrent_plans = int(self.get_parameter("max_concurrent_plans").value)

        self._joint_state_lock = threading.Lock()
        self._latest_joint_state: JointState | None = None
        self._latest_joint_state_time = 0.0
        self._publish_lock = threading.Lock()
        self._planning_pool = concurrent.futures.ThreadPoolExecutor(self.max_concurrent_plans, thread_name_prefix="planning")

        self._joint_state_group = MutuallyExclusiveCallbackGroup()
        self._plan_group = BoundedCallbackGroup(self.max_concurrent_plans)
        self.create_subscription(
            JointState, "/joint_states", self._on_joint_state, qos_profile_sensor_data, callback_group=self._joint_state_group
        )
        reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.trajectory_publisher = self.create_publisher(JointTrajectory, "~/trajectory", reliable)
        self.profile_publisher = self.create_publisher(BaseWrenchProfile, "~/base_wrench_profile", reliable)
        self.marker_publisher = self.create_publisher(MarkerArray, "~/markers", latched)
        # Deep request queue: requests beyond max_concurrent_plans wait in the middleware, none dropped.
        self.service = self.create_service(
            PlanManeuver, "~/plan_maneuver", self._on_plan_maneuver,
            qos_profile=QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE), callback_group=self._plan_group,
        )
        self.get_logger().info(
            f"ready: robot '{self.robot.name}' joints {self.robot.joint_names}, base frame '{self.base_frame}', "
            f"service {self.resolve_service_name('~/plan_maneuver')}"
        )

    # ------------------------------------------------------------------------------ inputs
    def _on_joint_state(self, msg: JointState) -> None:
        with self._joint_state_lock:
            self._latest_joint_state = msg
            self._latest_joint_state_time = time.monotonic()

    def latest_start(self) -> JointState:
        """The latest /joint_states restricted to the robot's joints; InvalidStartError if none or stale."""
        timeout = float(self.get_parameter("joint_state_timeout").value)
        with self._joint_state_lock:
            msg, received = self._latest_joint_state, self._latest_joint_state_time
        if msg is None:
            raise InvalidStartError("the request's start is empty and no /joint_states message has arrived yet")
        age = time.monotonic() - received
        if age > timeout:
            raise InvalidStartError(
                f"the request's start is empty and the latest /joint_states is stale: {age:.3f} s old, "
                f"more than joint_state_timeout {timeout:g} s"
            )
        return requests.select_robot_joints(msg, self.robot.joint_names)

    def defaults(self) -> PlannerDefaults:
        """The current values of the parameters a request may override."""
        value = lambda name: self.get_parameter(name).value  # noqa: E731
        return PlannerDefaults(
            method=value("method"), circle_segments=value("circle_segments"), time_steps=value("time_steps"),
            via_samples=value("via_samples"), gravity=tuple(value("gravity")), output_rate_hz=value("output_rate"),
            collision_margin=value("collision_margin"), planning_timeout=value("planning_timeout"),
            max_iterations=value("max_iterations"), joint_limits=self.joint_limits,
        )

    # ------------------------------------------------------------------------------ service
    def _on_plan_maneuver(self, request, response):
        received = time.monotonic()
        try:
            response = self.plan(request, received)
        except Exception as exc:  # every request gets an answer, whatever went wrong
            response = responses.error_response(exc)
            if isinstance(exc, PeakforceError):
                self.get_logger().warning(f"plan_maneuver refused ({code_name(exc)}): {exc}")
            else:
                self.get_logger().error(f"plan_maneuver failed with an internal error: {type(exc).__name__}: {exc}")
        return response

    def plan(self, request, received: float) -> PlanManeuver.Response:
        """Validate ``request``, plan within the planning timeout, publish and return the SUCCESS response."""
        from peakforce_ros.robot import plan_maneuver

        defaults = self.defaults()
        deadline = received + defaults.planning_timeout
        duration = requests.request_duration(request, defaults.output_rate_hz)
        start = self.latest_start() if _is_empty(request.start) else request.start
        q_start = requests.joint_state_vector(self.robot, start, "start")
        q_goal = requests.joint_state_vector(self.robot, request.goal, "goal")
        boxes = requests.obstacle_boxes_from_request(request, self.base_frame, self.robot)
        options = requests.maneuver_options(request, defaults, self.robot)

        def job():
            remaining = deadline - time.monotonic()
            if remaining <= 0.0:
                raise PlanningTimeoutError(
                    f"planning did not start within planning_timeout {defaults.planning_timeout:g} s (the planner is busy)"
                )
            timed_options = requests.with_timeout(options, remaining)
            return plan_maneuver(self.robot, q_start, q_goal, duration, boxes, timed_options)

        future = self._planning_pool.submit(job)
        try:
            result = future.result(timeout=max(deadline - time.monotonic(), 0.0) + TIMEOUT_GRACE_S)
        except concurrent.futures.TimeoutError:
            future.cancel()
            raise PlanningTimeoutError(
                f"planning did not finish within planning_timeout {defaults.planning_timeout:g} s"
            ) from None
        requests.check_result_size(result, request, defaults.output_rate_hz)
        planning_time = time.monotonic() - received
        stamp = self.get_clock().now().to_msg()
        response, trajectory, profile = responses.success_response(
            self.in_base_frame(result), self.robot, options.method, stamp, self.base_frame, planning_time
        )
        to_base = self.base_placement.inverse()
        markers = plan_markers(
            [box.moved(to_base, self.base_frame) for box in boxes],
            self.robot.points_in_frame(self.cm_path(result), self.base_frame),
            [self.robot.points_in_frame(self.robot.to_base_frame(v.position), self.base_frame) for v in (result.cm_vias or ())],
            self.base_frame, stamp,
        )
        with self._publish_lock:
            self.trajectory_publisher.publish(trajectory)
            self.profile_publisher.publish(profile)
            self.marker_publisher.publish(markers)
        self.get_logger().info(f"plan_maneuver: {response.message}")
        return response

    def in_base_frame(self, result):
        """``result`` (robot layer: root frame) with its base wrench expressed in ``base_frame``."""
        return dataclasses.replace(result, base_wrench=result.base_wrench.expressed_in(self.base_placement, self.base_frame))

    def cm_path(self, result) -> np.ndarray:
        """The CM path of the planned joint trajectory (m, base frame), at most MARKER_PATH_POINTS points."""
        positions = np.asarray(result.trajectory.positions)
        step = max(1, int(np.ceil(len(positions) / MARKER_PATH_POINTS)))
        rows = list(range(0, len(positions), step))
        if rows and rows[-1] != len(positions) - 1:
            rows.append(len(positions) - 1)
        return np.array([self.robot.cm_position_3d(positions[k]) for k in rows]).reshape(-1, 3)

    def destroy_node(self):
        self._planning_pool.shutdown(wait=False, cancel_futures=True)
        return super().destroy_node()


def main(args=None):
    return run_node("peakforce_planner", PlannerNode, lambda node: MultiThreadedExecutor(num_threads=node.max_concurrent_plans + 2), args=args)


if __name__ == "__main__":
    sys.exit(main())
