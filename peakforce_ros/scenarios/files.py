"""Scenario files: reading, the key checks and planner blocks both schemas share, and where
the shipped data files live.

A scenario with a top-level ``robot`` key is a robot scenario (:mod:`peakforce_ros.scenarios.robot`);
anything else is a CM-space scenario (:mod:`peakforce_ros.scenarios.cm`). Every error is an
InvalidRequestError whose message names the key and the value.
"""

from __future__ import annotations

from pathlib import Path

import yaml

from peakforce_ros.cm_planner import ViaConstraint
from peakforce_ros.data_files import data_file, share_directory
from peakforce_ros.errors import InvalidRequestError

#: Methods whose name may also key a per-method settings block under ``planner``.
METHOD_NAMES = ("exact", "paper", "lp")
#: Keys of one CM via (``vias`` of a CM scenario, ``cm_vias`` of a robot scenario).
VIA_KEYS = {"position", "kind", "direction", "earliest", "latest"}


def load_scenario_file(path) -> dict:
    """The parsed YAML mapping of a scenario file; InvalidRequestError if unreadable or not a mapping."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise InvalidRequestError(f"cannot read scenario file {str(path)!r}: {exc.strerror or exc}") from exc
    except UnicodeDecodeError as exc:
        raise InvalidRequestError(f"scenario file {str(path)!r} is not UTF-8 text (byte {exc.start}: "
                                  f"{exc.object[exc.start:exc.start + 1]!r})") from exc
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark is not None else ""
        raise InvalidRequestError(f"scenario file {str(path)!r} is not valid YAML{where}") from exc
    if not isinstance(data, dict):
        raise InvalidRequestError(f"scenario file {str(path)!r} must hold a mapping, got {type(data).__name__}")
    return data


def is_robot_scenario(data: dict) -> bool:
    """True when the scenario describes a robot (a top-level ``robot`` key)."""
    return "robot" in data


def check_keys(mapping, allowed, where: str) -> None:
    """Refuse a non-mapping or a key outside ``allowed`` (InvalidRequestError naming the key and where)."""
    if not isinstance(mapping, dict):
        raise InvalidRequestError(f"{where} must be a mapping, got {mapping!r}")
    unknown = sorted(set(mapping) - set(allowed))
    if unknown:
        raise InvalidRequestError(f"unknown key {unknown[0]!r} in {where}; expected some of {sorted(allowed)}")


def check_planner_block(planner, planner_keys) -> dict:
    """The ``planner`` mapping (``{}`` when absent), its keys and its per-method blocks checked."""
    planner = planner or {}
    check_keys(planner, set(planner_keys) | set(METHOD_NAMES), "'planner'")
    for method in METHOD_NAMES:
        if method in planner:
            check_keys(planner[method] or {}, set(planner_keys) - {"method"}, f"'planner.{method}'")
    return dict(planner)


def planner_settings(planner: dict, overrides: dict) -> dict:
    """Planner settings, later wins: ``planner`` keys, the ``planner.<method>`` block, the
    non-None ``overrides``; ``method`` is the override's, else the scenario's, else exact."""
    settings = {key: value for key, value in planner.items() if key not in METHOD_NAMES}
    method = overrides.get("method") or settings.get("method", "exact")
    settings.update(planner.get(method) or {})
    settings.update({key: value for key, value in overrides.items() if value is not None and key != "method"})
    settings["method"] = method
    return settings


def via_constraints(raw_vias, key: str, label: str, need_position: bool = False) -> tuple:
    """ViaConstraints from the list under ``key``; errors name the via as ``f"{label} {index}"``."""
    if not isinstance(raw_vias, list):
        raise InvalidRequestError(f"'{key}' must be a list of mappings, got {raw_vias!r}")
    vias = []
    for index, raw in enumerate(raw_vias):
        check_keys(raw, VIA_KEYS, f"{label} {index}")
        if need_position and "position" not in raw:
            raise InvalidRequestError(f"{label} {index} needs a 'position'")
        try:
            vias.append(ViaConstraint(**raw))
        except InvalidRequestError as exc:
            raise InvalidRequestError(f"{label} {index}: {exc}") from exc
    return tuple(vias)


def package_roots() -> list[Path]:
    """The folder holding the package's ``config/`` (:func:`peakforce_ros.data_files.share_directory`)."""
    return [share_directory()]


def scenario_folder() -> Path:
    """``config/scenarios`` of the source checkout, else of the installed share directory."""
    return data_file("config", "scenarios")
