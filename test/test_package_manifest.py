"""package.xml declares every third-party import of peakforce_ros/ and launch/ under its rosdep key.

The imports are collected with ``ast``; each top-level module name maps to a rosdep key through
IMPORT_KEYS, so a new import without a key (or a key missing from package.xml) fails here.
"""

import ast
import pathlib
import sys
import xml.etree.ElementTree as ET

import yaml

REPO_ROOT = pathlib.Path(__file__).resolve().parents[1]

#: Top-level import name -> rosdep key (ROS packages by name; rosdistro's python3-* keys; pip keys).
IMPORT_KEYS = {
    # ROS 2 packages
    "rclpy": "rclpy",
    "ament_index_python": "ament_index_python",
    "builtin_interfaces": "builtin_interfaces",
    "std_msgs": "std_msgs",
    "geometry_msgs": "geometry_msgs",
    "sensor_msgs": "sensor_msgs",
    "trajectory_msgs": "trajectory_msgs",
    "visualization_msgs": "visualization_msgs",
    "diagnostic_msgs": "diagnostic_msgs",
    "rcl_interfaces": "rcl_interfaces",
    "peakforce_interfaces": "peakforce_interfaces",
    "launch": "launch",
    "launch_ros": "launch_ros",
    # ROS packages with Python bindings (ros-jazzy-pinocchio, ros-jazzy-coal)
    "pinocchio": "pinocchio",
    "coal": "coal",
    # rosdistro rosdep/python.yaml, system packages
    "numpy": "python3-numpy",
    "scipy": "python3-scipy",
    "yaml": "python3-yaml",
    "matplotlib": "python3-matplotlib",
    "tqdm": "python3-tqdm",
    "pytest": "python3-pytest",
    "hypothesis": "python3-hypothesis",
    # pip keys: rosdistro's
    "mujoco": "python3-mujoco-pip",
    "toppra": "python3-toppra-pip",
    # pip keys: rosdep/peakforce_ros.yaml of this repository
    "clarabel": "python3-clarabel-pip",
    "highspy": "python3-highspy-pip",
    "ompl": "python3-ompl-pip",
    "ruckig": "python3-ruckig-pip",
    "example_robot_data": "python3-example-robot-data-pip",
}
#: ROS packages whose nodes launch/ starts (``Node(package=...)``), declared to run, never imported.
LAUNCHED_PACKAGES = {"robot_state_publisher"}
#: pip keys that rosdistro's rosdep/python.yaml defines (checked there, 2026); others must be in rosdep/peakforce_ros.yaml.
ROSDISTRO_PIP_KEYS = {"python3-mujoco-pip", "python3-toppra-pip"}
RUN_TAGS = ("depend", "exec_depend")
TEST_TAGS = ("depend", "exec_depend", "test_depend")


def third_party_imports(folder: pathlib.Path, root: pathlib.Path = REPO_ROOT) -> dict:
    """Top-level names of absolute imports outside the standard library and peakforce_ros -> first file."""
    found = {}
    for path in sorted(folder.rglob("*.py")):
        tree = ast.parse(path.read_text(), filename=str(path))
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            else:
                continue
            for name in names:
                top = name.split(".")[0]
                if top not in sys.stdlib_module_names and top != "peakforce_ros" and top != "__future__":
                    found.setdefault(top, str(path.relative_to(root)))
    return found


def manifest_keys(*tags) -> set:
    root = ET.parse(REPO_ROOT / "package.xml").getroot()
    return {element.text.strip() for tag in tags for element in root.findall(tag)}


def missing(imports: dict, declared: set) -> list:
    problems = []
    for name, path in sorted(imports.items()):
        key = IMPORT_KEYS.get(name)
        if key is None:
            problems.append(f"{name} (imported in {path}) has no rosdep key in IMPORT_KEYS")
        elif key not in declared:
            problems.append(f"{name} (imported in {path}): rosdep key {key} is not in package.xml")
    return problems


def test_every_package_import_is_declared_for_running():
    imports = third_party_imports(REPO_ROOT / "peakforce_ros")
    imports.update(third_party_imports(REPO_ROOT / "launch"))
    assert {"rclpy", "pinocchio", "coal", "clarabel", "launch_ros"} <= set(imports)  # the scan sees them
    assert missing(imports, manifest_keys(*RUN_TAGS)) == []


def test_every_launched_package_is_declared():
    launched = set()
    for path in (REPO_ROOT / "launch").glob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Call):
                launched.update(k.value.value for k in node.keywords if k.arg == "package" and isinstance(k.value, ast.Constant))
    launched.discard("peakforce_ros")
    assert launched <= LAUNCHED_PACKAGES, sorted(launched - LAUNCHED_PACKAGES)
    assert launched <= manifest_keys(*RUN_TAGS), sorted(launched - manifest_keys(*RUN_TAGS))


def test_every_test_import_is_declared():
    imports = third_party_imports(REPO_ROOT / "test")
    for helper in (REPO_ROOT / "test").glob("*.py"):  # the tests' own helper modules (ros_processes ...)
        imports.pop(helper.stem, None)
    assert missing(imports, manifest_keys(*TEST_TAGS)) == []


def test_every_declared_key_is_known_and_pip_keys_resolve():
    declared = manifest_keys(*TEST_TAGS)
    known = set(IMPORT_KEYS.values()) | LAUNCHED_PACKAGES
    assert declared <= known, sorted(declared - known)
    ours = yaml.safe_load((REPO_ROOT / "rosdep" / "peakforce_ros.yaml").read_text())
    for key in sorted(k for k in declared if k.endswith("-pip")):
        assert key in ROSDISTRO_PIP_KEYS or key in ours, f"pip key {key} is defined neither by rosdistro nor rosdep/peakforce_ros.yaml"
    for key, rule in ours.items():
        assert key in declared, f"rosdep/peakforce_ros.yaml defines {key}, which package.xml does not use"
        assert rule["debian"]["pip"]["packages"], key


def test_a_new_import_without_a_key_is_reported(tmp_path):
    (tmp_path / "module.py").write_text("import numpy\nimport os.path\nfrom some_new_library.sub import thing\n")
    problems = missing(third_party_imports(tmp_path, root=tmp_path), {"python3-numpy"})
    assert problems == ["some_new_library (imported in module.py) has no rosdep key in IMPORT_KEYS"]
    assert missing(third_party_imports(tmp_path, root=tmp_path), set())[0] == (
        "numpy (imported in module.py): rosdep key python3-numpy is not in package.xml"
    )
