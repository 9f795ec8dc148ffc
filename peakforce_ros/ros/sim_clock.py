"""How well ``sim_arm`` keeps to the wall clock while the planner plans beside it (a ROS benchmark).

Starts ``sim_arm`` (the paper's two-link arm) and ``planner_node`` as processes, sends ``sim_arm`` a
maneuver of ``duration`` s on its controller topic (zero stamp: start on receipt) and, while it runs,
keeps the planner busy with the paper's request, one after the other. Every sensor message
(``/base_ft_sensor/wrench``, stamped with simulation time) is recorded with its arrival time on the
wall clock. ``sim_arm`` stamps step ``k`` at ``start + k h``, so the arrival minus the stamp is how far
the simulation runs behind the wall clock, plus the delivery delay to this process (which only ever
adds). The drift is the growth of the smallest lag (the simulation's own lag, free of delivery delays
but one) from the first to the last 0.5 s of the maneuver, divided by its duration: a simulation that
keeps real time has zero drift, one at 99 % speed 1 %. The same growth of the median lag (delivery
delays included) is reported beside it.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass

import numpy as np
import rclpy
from builtin_interfaces.msg import Time
from geometry_msgs.msg import WrenchStamped
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy
from trajectory_msgs.msg import JointTrajectory

from peakforce_ros.cm_planner import ViaConstraint
from peakforce_ros.robot import ManeuverOptions, RobotModel, plan_maneuver
from peakforce_ros.ros.client import PlannerClient, paper_request
from peakforce_ros.ros.messages import trajectory_to_msg
from peakforce_ros.ros.node_processes import NodeProcess, params_file_arguments, stop_nodes
from peakforce_ros.scenarios.paper import PAPER_CM_VIA, PAPER_Q_GOAL, PAPER_Q_START

CONTROLLER_TOPIC = "/joint_trajectory_controller/joint_trajectory"
WRENCH_TOPIC = "/base_ft_sensor/wrench"


@dataclass(frozen=True)
class ClockDrift:
    """``duration`` (s): the maneuver; ``messages``: sensor messages received during it (expected:
    ``expected``); ``lag_start`` / ``lag_end`` (s): smallest arrival minus stamp over its first and last
    0.5 s; ``drift``: (lag_end - lag_start) / duration; ``median_drift``: the same with the median lag;
    ``max_lag`` (s); ``plans``: planner requests answered meanwhile."""

    duration: float
    messages: int
    expected: int
    lag_start: float
    lag_end: float
    drift: float
    median_drift: float
    max_lag: float
    plans: int


def measure_sim_arm_drift(duration: float = 10.0) -> ClockDrift:
    """Run the measurement described in the module docstring (needs ROS_DOMAIN_ID set)."""
    robot = RobotModel.paper_two_link()
    plan = plan_maneuver(robot, np.array(PAPER_Q_START), np.array(PAPER_Q_GOAL), duration,
                         options=ManeuverOptions(cm_vias=(ViaConstraint(position=PAPER_CM_VIA),)))
    processes = {
        "sim_arm": NodeProcess("sim_arm", params_file_arguments("sim_arm.yaml")),
        "planner_node": NodeProcess("planner_node", params_file_arguments("planner.yaml")),
    }
    arrivals, stamps = [], []
    try:
        for name, process in processes.items():
            if not process.wait_for_output("ready", timeout=60.0):
                raise RuntimeError(f"{name} did not start:\n{process.output()}")
        context = rclpy.Context()
        rclpy.init(context=context)
        node = rclpy.create_node("sim_clock_benchmark", context=context)
        reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        publisher = node.create_publisher(JointTrajectory, CONTROLLER_TOPIC, reliable)
        lock = threading.Lock()

        def on_wrench(msg):
            now = time.time()
            with lock:
                arrivals.append(now)
                stamps.append(msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec)

        node.create_subscription(WrenchStamped, WRENCH_TOPIC, on_wrench, QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        stop = threading.Event()

        def spin():
            while not stop.is_set():
                executor.spin_once(timeout_sec=0.05)

        spinner = threading.Thread(target=spin, daemon=True)
        spinner.start()
        deadline = time.monotonic() + 30.0
        while publisher.get_subscription_count() == 0 and time.monotonic() < deadline:
            time.sleep(0.05)
        plans = 0
        with PlannerClient("sim_clock_planner_client", topics=()) as client:
            if not client.wait_for_service(60.0):
                raise RuntimeError("the planner's service did not appear")
            sent = time.time()
            publisher.publish(trajectory_to_msg(robot.joint_names, plan.trajectory, Time(), robot.base_frame))
            while time.time() < sent + duration:
                client.call(paper_request(), timeout=30.0)
                plans += 1
        time.sleep(0.5)
        stop.set()
        spinner.join()
        executor.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=context)
    finally:
        stop_nodes(processes)
    return clock_drift(arrivals, stamps, sent, duration, plans)


def clock_drift(arrivals, stamps, sent: float, duration: float, plans: int) -> ClockDrift:
    """The :class:`ClockDrift` of sensor messages stamped ``stamps`` (s, simulation time, which starts
    on the wall clock) that arrived at ``arrivals`` (s, wall clock), for a maneuver sent at ``sent`` (s,
    wall clock) lasting ``duration`` s. RuntimeError, saying how many arrived, when the first or the
    last 0.5 s of the maneuver has no message (the drift cannot be measured then)."""
    arrivals_array, stamps_array = np.asarray(arrivals, dtype=float), np.asarray(stamps, dtype=float)
    during = (stamps_array >= sent) & (stamps_array <= sent + duration)
    lag = arrivals_array[during] - stamps_array[during]
    t = stamps_array[during] - sent
    first, last = t < 0.5, t > duration - 0.5
    if not first.any() or not last.any():
        raise RuntimeError(
            f"no sensor message in the {'first' if not first.any() else 'last'} 0.5 s of the {duration:g} s maneuver "
            f"({int(np.count_nonzero(during))} of {len(stamps_array)} messages within it): cannot measure the drift"
        )
    lag_start, lag_end = float(lag[first].min()), float(lag[last].min())
    median_growth = float(np.median(lag[last]) - np.median(lag[first]))
    return ClockDrift(duration=duration, messages=int(np.count_nonzero(during)), expected=int(round(duration * 1000)),
                      lag_start=lag_start, lag_end=lag_end, drift=(lag_end - lag_start) / duration,
                      median_drift=median_growth / duration, max_lag=float(lag.max()), plans=plans)
