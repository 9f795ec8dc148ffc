"""launch/peakforce.launch.py (launch packages are not installed here): it compiles, and every executable,
node name, parameter file, parameter name and remapped topic it refers to exists."""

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
    "checker_node": {"/peakforce_planner/trajectory", "/peakforce_planner/base_wrench_profile", "/joint_states"},
    "fake_arm": {"/peakforce_planner/trajectory"},
}


def node_calls():
    tree = ast.parse(LAUNCH_FILE.read_text(), filename=str(LAUNCH_FILE))
    calls = [n for n in ast.walk(tree) if isinstance(n, ast.Call) and getattr(n.func, "id", None) == "Node"]
    return [{k.arg: k.value for k in call.keywords} for call in calls]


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
        for mapping in [n for n in ast.walk(call["parameters"]) if isinstance(n, ast.Dict)]:
            assert {ast.literal_eval(k) for k in mapping.keys} <= set(declared)
        if "remappings" in call:
            for source, _target in ast.literal_eval(call["remappings"]):
                assert source in SUBSCRIBED_TOPICS[executable], (executable, source)
                module = REPO_ROOT / "peakforce_ros" / "ros" / f"{executable}.py"
                assert f'"{source}"' in module.read_text(), (module, source)
