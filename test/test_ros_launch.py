"""launch/peakforce.launch.py (launch packages are not installed here): it compiles, every executable,
node name, parameter file, parameter name and remapped topic it refers to exists, no remapping is a
no-op, and one robot description (robot_state_publisher's /robot_description) serves the three nodes."""

import ast
import os
import pathlib

import yaml
from ament_index_python.packages import get_package_share_directory

from peakforce_ros.ros.parameters import CHECKER_PARAMETERS, FAKE_ARM_PARAMETERS, PLANNER_PARAMETERS, spec_by_name
from ros_processes import executable_path

REPO_ROOT = pathlib.Path(__file__).resolve().parents[1]
LAUNCH_FILE = REPO_ROOT / "launch" / "peakforce.launch.py"
EXPECTED = {
    "planner_node": ("peakforce_planner", PLANNER_PARAMETERS, "planner.yaml"),
    "checker_node": ("reaction_checker", CHECKER_PARAMETERS, "checker.yaml"),
    "fake_arm": ("fake_arm", FAKE_ARM_PARAMETERS, "fake_arm.yaml"),
}
SUBSCRIBED_TOPICS = {
    "checker_node": {"/peakforce_planner/trajectory", "/peakforce_planner/base_wrench_profile",
                     "/peakforce_planner/execution", "/joint_states"},
}


def node_calls(package="peakforce_ros"):
    """The keyword arguments of every ``Node(...)`` of ``package`` in the launch file."""
    tree = ast.parse(LAUNCH_FILE.read_text(), filename=str(LAUNCH_FILE))
    calls = [n for n in ast.walk(tree) if isinstance(n, ast.Call) and getattr(n.func, "id", None) == "Node"]
    keywords = [{k.arg: k.value for k in call.keywords} for call in calls]
    return [k for k in keywords if ast.literal_eval(k["package"]) == package]


def parameter_dicts(call) -> dict:
    """The literal ``{name: value}`` parameters of one Node call, merged."""
    merged = {}
    for mapping in [n for n in ast.walk(call["parameters"]) if isinstance(n, ast.Dict)]:
        for key, value in zip(mapping.keys, mapping.values):
            merged[ast.literal_eval(key)] = value
    return merged


def strings(node):
    return [n.value for n in ast.walk(node) if isinstance(n, ast.Constant) and isinstance(n.value, str)]


def test_launch_file_compiles_and_is_declarative():
    source = LAUNCH_FILE.read_text()
    compile(source, str(LAUNCH_FILE), "exec")
    tree = ast.parse(source)
    functions = [n.name for n in tree.body if isinstance(n, ast.FunctionDef)]
    assert functions == ["generate_launch_description"]
    assert os.path.isfile(pathlib.Path(get_package_share_directory("peakforce_ros")) / "launch" / "peakforce.launch.py")


def test_every_node_executable_parameter_file_and_name_exists():
    calls = node_calls()
    assert sorted(ast.literal_eval(c["executable"]) for c in calls) == sorted(EXPECTED)
    share_config = pathlib.Path(get_package_share_directory("peakforce_ros")) / "config"
    for call in calls:
        executable = ast.literal_eval(call["executable"])
        assert ast.literal_eval(call["package"]) == "peakforce_ros"
        assert executable_path(executable).is_file(), executable
        node_name, specs, expected_file = EXPECTED[executable]
        assert ast.literal_eval(call["name"]) == node_name
        files = [s for s in strings(call["parameters"]) if s.endswith(".yaml")]
        assert files == [expected_file]
        assert (share_config / expected_file).is_file()
        content = yaml.safe_load((REPO_ROOT / "config" / expected_file).read_text())
        declared = spec_by_name(specs)
        assert set(content[node_name]["ros__parameters"]) <= set(declared)
        assert set(parameter_dicts(call)) <= set(declared)
        if "remappings" in call:
            for source, target in ast.literal_eval(call["remappings"]):
                assert source != target, f"{executable}: remapping {source} to itself does nothing"
                assert source in SUBSCRIBED_TOPICS[executable], (executable, source)
                module = REPO_ROOT / "peakforce_ros" / "ros" / f"{executable}.py"
                assert f'"{source}"' in module.read_text(), (module, source)


def test_one_robot_description_serves_the_three_nodes():
    publishers = node_calls("robot_state_publisher")
    assert len(publishers) == 1
    assert ast.literal_eval(publishers[0]["executable"]) == "robot_state_publisher"
    assert "robot_description" in parameter_dicts(publishers[0])
    urdf_default = [s for s in strings(ast.parse(LAUNCH_FILE.read_text())) if s.endswith(".urdf")]
    assert urdf_default == ["two_link.urdf"] and (REPO_ROOT / "config" / "urdf" / "two_link.urdf").is_file()
    for call in node_calls():
        executable = ast.literal_eval(call["executable"])
        node_name, _specs, parameter_file = EXPECTED[executable]
        values = parameter_dicts(call)
        assert ast.literal_eval(values["robot_description_from_topic"]) is True, executable
        # nothing else chooses a robot: not in the launch file, not in the node's parameter file
        assert not {"robot_description", "robot_name", "urdf_path"} & set(values), executable
        content = yaml.safe_load((REPO_ROOT / "config" / parameter_file).read_text())[node_name]["ros__parameters"]
        assert not any(content.get(name) for name in ("robot_description", "robot_name", "urdf_path")), parameter_file
