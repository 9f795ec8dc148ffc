"""A planner stopped (SIGINT) while it plans answers the requests it holds, then exits promptly and cleanly."""

import pathlib
import signal
import time

from peakforce_interfaces.srv import PlanManeuver

from peakforce_ros.ros.client import PlannerClient, paper_request
from ros_processes import NodeProcess, wait_until

REPO_ROOT = pathlib.Path(__file__).resolve().parents[1]
Response = PlanManeuver.Response


def test_sigint_during_a_plan_answers_interrupted_and_exits_zero():
    planner = NodeProcess("planner_node", ["--ros-args", "--params-file", str(REPO_ROOT / "config" / "planner.yaml"),
                                           "-p", "planning_timeout:=120.0", "-p", "max_concurrent_plans:=1"])
    try:
        assert planner.wait_for_output("ready", timeout=60), planner.output()
        with PlannerClient("stop_client", topics=()) as client:
            assert client.wait_for_service(30.0)
            # connected first (a request sent before the client's writer is matched may be lost)
            assert client.call(paper_request(cm_via=None), timeout=30.0).error_code == Response.SUCCESS
            heavy = paper_request()
            heavy.method, heavy.time_steps, heavy.circle_segments, heavy.via_samples = "lp", 500, 64, 1
            received = planner.output().count(": received")
            futures = [client.call_async(heavy), client.call_async(paper_request())]  # one planning, one waiting
            # SIGINT only once the planner holds both (a request still in the middleware is never answered)
            assert wait_until(lambda: planner.output().count(": received") == received + 2, 30.0), planner.output()
            assert not any(f.done() for f in futures), "the heavy request should still be planning"
            stopped = time.monotonic()
            planner.process.send_signal(signal.SIGINT)
            responses = client.wait_all(futures, timeout=10.0)
            answered_after = time.monotonic() - stopped
        assert [r.error_code for r in responses] == [Response.INTERRUPTED, Response.INTERRUPTED], [r.message for r in responses]
        assert all("stopped" in r.message and r.plan_id for r in responses)
        assert answered_after < 3.0
        assert planner.process.wait(10) == 0
        output = planner.output()
        assert "2 request(s) still planning answered INTERRUPTED" in output
        assert "Traceback" not in output and "InvalidHandle" not in output
    finally:
        planner.stop()
