"""planner_node, sim_arm and checker_node as processes: a plan executed on the MuJoCo arm, checked by
the checker against the simulated F/T sensor under the base; a trajectory that does not start where
the arm is, refused."""

import time

import pytest
from diagnostic_msgs.msg import DiagnosticStatus
from builtin_interfaces.msg import Duration
from peakforce_interfaces.srv import PlanManeuver
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from peakforce_ros.demo import call_once_the_planner_sees_the_arm, wait_for_graph
from peakforce_ros.ros.checker_node import PLANNED_STATUS, SENSOR_STATUS
from peakforce_ros.ros.client import PlannerClient, paper_request
from peakforce_ros.ros.diagnostics import diagnostic_values
from peakforce_ros.ros.node_processes import SIM_WRENCH_BATCH_TOPIC, start_nodes, stop_nodes
from peakforce_ros.ros.sim_arm import REFUSED_STATUS
from peakforce_ros.scenarios.paper import PAPER_Q_START


@pytest.fixture(scope="module")
def nodes():
    processes = start_nodes(fake_arm=False, sim_arm=True)
    try:
        for name, process in processes.items():
            assert process.wait_for_output("ready", timeout=90.0), f"{name} did not start:\n{process.output()}"
        yield processes
    finally:
        codes = stop_nodes(processes)
        assert codes["sim_arm"] == 0, processes["sim_arm"].output()


def test_executed_plan_is_checked_against_the_simulated_sensor(nodes):
    with PlannerClient("sim_arm_test_client") as client:
        assert client.wait_for_service(60.0)
        assert client.wait_for("joint_states", timeout=30.0) is not None
        assert wait_for_graph(client.node, 60.0) == []
        # the graph shows the endpoints before DDS has matched the planner's volatile plan topics to the
        # checker: a plan published before that is lost to it (no verdict at all). As the demo does, plan a
        # probe (not executed) until its verdict arrives, then execute.
        probe = paper_request(goal=PAPER_Q_START, cm_via=None)
        assert client.wait_for_checker(probe, PLANNED_STATUS, 60.0), nodes["checker_node"].output()
        response = call_once_the_planner_sees_the_arm(client, paper_request(start=None, execute=True), 60.0)
        assert response.error_code == PlanManeuver.Response.SUCCESS, response.message
        status = client.wait_for_status(SENSOR_STATUS, timeout=60.0, plan_id=response.plan_id)
        assert status is not None, nodes["checker_node"].output()
        assert status.level == DiagnosticStatus.OK, status.message
        values = diagnostic_values(status)
        planned, measured = float(values["planned_peak_force"]), float(values["measured_peak_force"])
        assert planned == pytest.approx(response.peak_base_force, rel=1e-6)
        assert measured == pytest.approx(planned, rel=0.01)
        # the record is sim_arm's batches of its 1 kHz samples, and it has every sample of the maneuver
        assert values["wrench_topic"] == SIM_WRENCH_BATCH_TOPIC
        duration = response.trajectory.points[-1].time_from_start
        expected = round((duration.sec + 1e-9 * duration.nanosec) * 1000.0)
        assert abs(int(values["samples"]) - expected) <= 1, status.message
        assert float(values["coverage"]) > 0.99
        assert status.message.startswith("OK: measured peak base force ")


def test_a_trajectory_far_from_the_arm_is_refused_on_diagnostics(nodes):
    with PlannerClient("sim_arm_refusal_client") as client:
        state = client.wait_for("joint_states", timeout=30.0)
        assert state is not None
        publisher = client.node.create_publisher(JointTrajectory, "/joint_trajectory_controller/joint_trajectory", 10)
        deadline = time.monotonic() + 30.0
        while publisher.get_subscription_count() == 0 and time.monotonic() < deadline:
            time.sleep(0.05)
        far = JointTrajectory(joint_names=list(state.name))
        for seconds, offset in ((0, 0.5), (1, 0.6)):
            far.points.append(JointTrajectoryPoint(positions=[p + offset for p in state.position],
                                                   velocities=[0.0] * len(state.name),
                                                   time_from_start=Duration(sec=seconds)))
        since = time.monotonic()
        publisher.publish(far)
        status = client.wait_for_status(REFUSED_STATUS, timeout=20.0, since=since)
        assert status is not None, nodes["sim_arm"].output()
        assert status.level == DiagnosticStatus.ERROR and "start_tolerance" in status.message
        later = client.wait_for("joint_states", timeout=5.0, since=time.monotonic())
        assert later.position == pytest.approx(list(state.position), abs=1e-9)  # it did not move
