"""PlanManeuver responses and BaseWrenchProfile messages reach Python with their samples built in bulk.

rclpy turns a received message into Python objects with the converter in the ``_CONVERT_TO_PY``
capsule of its class's metaclass. :func:`install` puts ``_response_conversion``'s converters there
for ``PlanManeuver_Response`` and ``BaseWrenchProfile`` (``src/response_conversion.c``): the same
objects, of the same classes and with the same values, in a sixth of the CPU (the generated
converters build the trajectory's points, the profile's durations and wrenches one constructor and
one property call at a time: about 6.5 ms for the paper maneuver's response with its 502 samples, 1 ms
in bulk). ``peakforce_interfaces.srv`` and ``peakforce_interfaces.msg`` call it on import, so every
Python client of the service and every subscriber of a wrench profile has it. Left out (the generated
converters stay) when ``ROS_PYTHON_CHECK_FIELDS`` is "1" (the generated constructors then check every
field), when the message classes do not keep their fields in ``_<field>`` slots, when the type support
or the extension is missing, and when ``PEAKFORCE_GENERATED_CONVERSION`` is "1" (for comparisons).
"""

from __future__ import annotations

import importlib
import os

#: Message classes whose instances the bulk converters make themselves (module, class).
BULK_CLASSES = (("trajectory_msgs.msg", "JointTrajectoryPoint"), ("builtin_interfaces.msg", "Duration"),
                ("geometry_msgs.msg", "Wrench"), ("geometry_msgs.msg", "Vector3"))
#: (module, metaclass, capsule attribute, the extension's function that wraps the generated converter's capsule)
CONVERTED = (
    ("peakforce_interfaces.srv._plan_maneuver", "Metaclass_PlanManeuver_Response", "_CONVERT_TO_PY", "wrap_response"),
    ("peakforce_interfaces.srv._plan_maneuver", "Metaclass_PlanManeuver_Response", "_CONVERT_FROM_PY",
     "wrap_response_from_py"),
    ("peakforce_interfaces.msg._base_wrench_profile", "Metaclass_BaseWrenchProfile", "_CONVERT_TO_PY", "wrap_profile"),
)


def _plain_slots(cls) -> bool:
    """Whether generated message class ``cls`` keeps every field in slot ``_<field>`` (and its checks flag)."""
    slots = set(getattr(cls, "__slots__", ()))
    fields = getattr(cls, "get_fields_and_field_types", dict)()
    return bool(fields) and "_check_fields" in slots and all(f"_{name}" in slots for name in fields)


def applies() -> bool:
    """Whether the bulk converters give what the generated ones give here (see the module docstring)."""
    if os.environ.get("ROS_PYTHON_CHECK_FIELDS") == "1" or os.environ.get("PEAKFORCE_GENERATED_CONVERSION") == "1":
        return False
    return all(_plain_slots(getattr(importlib.import_module(module), name)) for module, name in BULK_CLASSES)


def _install_one(module: str, metaclass_name: str, attribute: str, wrapper: str) -> bool:
    metaclass = getattr(importlib.import_module(module), metaclass_name)
    flag = f"_bulk{attribute}"  # e.g. _bulk_CONVERT_TO_PY
    if getattr(metaclass, flag, False):
        return True
    from peakforce_interfaces import _response_conversion

    if metaclass._TYPE_SUPPORT is None:
        # sets the generated capsules (rclpy then leaves them as they are) and imports the types of the fields,
        # which may install this converter already (peakforce_interfaces.msg does on import)
        metaclass.__import_type_support__()
        if getattr(metaclass, flag, False):
            return True
    generated = getattr(metaclass, attribute)
    if generated is None:  # the type support did not import: nothing to replace
        return False
    setattr(metaclass, attribute, getattr(_response_conversion, wrapper)(generated))
    setattr(metaclass, f"_GENERATED{attribute}", generated)  # kept for comparisons (test_ros_response_conversion.py)
    setattr(metaclass, flag, True)
    return True


def install() -> bool:
    """Put the bulk converters into their metaclasses (once each); True if all are there."""
    try:
        if not applies():
            return False
        return all([_install_one(*item) for item in CONVERTED])
    except ImportError:
        return False
