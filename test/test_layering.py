"""The dependency direction of the package, checked on every module's own import statements.

Layers, lowest first (a module may import its own package and lower layers only; packages on the
same layer do not import each other):

    errors < cm_planner, control, data_files < robot < sim < scenarios < compare, viz < ros < bench, cli < demo

Only ``ros``, the service benchmark and the demo talk ROS. The figures (``viz``) import nothing of
the project: they plot the data they are given. The imports are read with ``ast`` from the source,
including imports inside functions, so a lazy import cannot hide a wrong direction; every module
is also imported, so that none is broken or left out of the walk.
"""

from __future__ import annotations

import ast
import importlib
from pathlib import Path

import pytest

import peakforce_ros

PACKAGE_DIR = Path(peakforce_ros.__file__).resolve().parent

#: Layer of each top-level part of the package (lower imports nothing higher).
LAYERS = {
    "errors": 0,
    "cm_planner": 1,
    "control": 1,  # a joint trajectory controller's semantics, without ROS
    "data_files": 1,  # where config/ is: the checkout, else share/peakforce_ros (ament index)
    "robot": 2,
    "sim": 3,
    "scenarios": 4,
    "compare": 5,
    "viz": 5,
    "ros": 6,
    "bench": 7,
    "cli": 7,
    "demo": 8,
}
#: Modules that may import ROS client libraries and message packages.
ROS_MODULES = ("peakforce_ros.ros", "peakforce_ros.bench.service", "peakforce_ros.demo")
ROS_IMPORTS = ("rclpy", "peakforce_interfaces", "builtin_interfaces", "std_msgs", "sensor_msgs", "geometry_msgs",
               "trajectory_msgs", "visualization_msgs", "diagnostic_msgs", "rcl_interfaces", "launch", "launch_ros")


def module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE_DIR.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def all_modules() -> dict[str, Path]:
    return {module_name(path): path for path in sorted(PACKAGE_DIR.rglob("*.py"))}


def imported_names(source: str, module: str, is_package: bool) -> set[str]:
    """Every module name imported anywhere in ``source`` (relative imports resolved)."""
    names = set()
    package = module if is_package else module.rpartition(".")[0]
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                base = ".".join(anchor + ([base] if base else []))
            names.add(base)
            # "from peakforce_ros.ros import client" imports the module peakforce_ros.ros.client
            names.update(f"{base}.{alias.name}" for alias in node.names if alias.name != "*")
    return names


def part(name: str) -> str | None:
    """The top-level part of the package a module belongs to (``ros``, ``errors`` ...), or None."""
    pieces = name.split(".")
    if pieces[0] != "peakforce_ros" or len(pieces) < 2:
        return None
    return pieces[1]


def layer_violations(module: str, imports: set[str]) -> list[str]:
    """The imports of ``module`` that go up (or sideways) in LAYERS, or into ROS outside ROS_MODULES."""
    own = part(module)
    found = []
    for name in sorted(imports):
        target = part(name)
        if own is None or target is None or target == own or target not in LAYERS:
            continue
        if own == "viz":
            found.append(f"{module} imports {name}: the figures plot what they are given")
        elif LAYERS[target] >= LAYERS[own]:
            found.append(f"{module} ({own}, layer {LAYERS[own]}) imports {name} ({target}, layer {LAYERS[target]})")
    if not module.startswith(ROS_MODULES):
        found += [f"{module} imports ROS ({name})" for name in sorted(imports) if name.split(".")[0] in ROS_IMPORTS]
    return found


def test_every_part_of_the_package_has_a_layer():
    parts = {part(name) for name in all_modules()} - {None}
    assert parts <= set(LAYERS), f"parts without a layer: {sorted(parts - set(LAYERS))}"
    assert {"cm_planner", "robot", "scenarios", "bench", "compare", "viz", "ros", "cli", "errors", "demo"} <= parts


def test_every_module_imports():
    modules = all_modules()
    assert len(modules) > 50
    for name in modules:
        importlib.import_module(name)


def test_no_module_imports_a_higher_layer():
    violations = []
    edges = 0
    for name, path in all_modules().items():
        imports = imported_names(path.read_text(), name, path.name == "__init__.py")
        edges += sum(1 for imported in imports if part(imported) not in (None, part(name)))
        violations += layer_violations(name, imports)
    assert edges > 50  # the walk saw the package's cross-layer imports
    assert not violations, "\n".join(violations)


@pytest.mark.parametrize("module, source, expected", [
    ("peakforce_ros.robot.model", "def f():\n    from peakforce_ros.scenarios import files\n", "imports peakforce_ros.scenarios"),
    ("peakforce_ros.cm_planner.planner", "import peakforce_ros.robot.model\n", "imports peakforce_ros.robot"),
    ("peakforce_ros.robot.wrench", "from ..ros import client\n", "imports peakforce_ros.ros"),
    ("peakforce_ros.compare.harness", "from peakforce_ros.viz.cm_figures import write_cm_figures\n", "imports peakforce_ros.viz"),
    ("peakforce_ros.viz.robot_figures", "from peakforce_ros.robot import plan_maneuver\n", "plot what they are given"),
    ("peakforce_ros.scenarios.robot", "import rclpy\n", "imports ROS (rclpy)"),
])
def test_the_check_catches_an_upward_import(module, source, expected):
    path_is_package = False
    violations = layer_violations(module, imported_names(source, module, path_is_package))
    assert any(expected in line for line in violations), violations


def test_downward_imports_pass_the_check():
    source = "from peakforce_ros.robot import RobotModel\nfrom peakforce_ros.errors import InvalidRequestError\nimport numpy\n"
    assert layer_violations("peakforce_ros.ros.planner_node", imported_names(source, "peakforce_ros.ros.planner_node", False)) == []


def test_the_yaml_files_repeat_the_papers_constants():
    """config/fake_arm.yaml and the paper scenario write the paper's numbers in YAML: the same as
    peakforce_ros.scenarios.paper."""
    import yaml

    from peakforce_ros.scenarios.files import scenario_folder
    from peakforce_ros.scenarios.paper import PAPER_DURATION, PAPER_JOINT_NAMES, PAPER_Q_GOAL, PAPER_Q_START

    config = scenario_folder().parent
    fake_arm = yaml.safe_load((config / "fake_arm.yaml").read_text())["fake_arm"]["ros__parameters"]
    assert tuple(fake_arm["initial_positions"]) == PAPER_Q_START
    scenario = yaml.safe_load((scenario_folder() / "paper_two_link.yaml").read_text())
    assert tuple(scenario["start"].items()) == tuple(zip(PAPER_JOINT_NAMES, PAPER_Q_START))
    assert tuple(scenario["goal"].items()) == tuple(zip(PAPER_JOINT_NAMES, PAPER_Q_GOAL))
    assert scenario["duration"] == PAPER_DURATION
