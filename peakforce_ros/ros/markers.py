"""RViz markers of one plan (visualization_msgs/MarkerArray), in the base frame."""

from __future__ import annotations

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point, Pose, Quaternion, Vector3
from std_msgs.msg import ColorRGBA, Header
from visualization_msgs.msg import Marker, MarkerArray

from peakforce_ros.ros.messages import points

MARKER_NAMESPACES = ("obstacles", "cm_path", "cm_vias")


def plan_markers(boxes, cm_positions, via_positions, frame_id: str, stamp: Time) -> MarkerArray:
    """RViz markers of one plan, in the base frame: obstacle boxes, the CM path, the CM via points.

    The array starts with a DELETEALL marker, so each new plan replaces the previous one
    completely; the other markers never expire (lifetime 0) and have ids 0..n-1 per namespace.
    ``cm_positions`` is (N, 2 or 3) metres, ``via_positions`` (V, 2 or 3) metres.
    """
    header = Header(stamp=stamp, frame_id=frame_id)
    markers = [Marker(header=header, action=Marker.DELETEALL)]
    for index, box in enumerate(boxes):
        center = np.asarray(box.center, dtype=float)
        quaternion = np.asarray(box.quaternion, dtype=float)
        size = np.asarray(box.size, dtype=float)
        markers.append(
            Marker(
                header=header, ns="obstacles", id=index, type=Marker.CUBE, action=Marker.ADD,
                pose=Pose(
                    position=Point(x=center[0], y=center[1], z=center[2]),
                    orientation=Quaternion(x=quaternion[0], y=quaternion[1], z=quaternion[2], w=quaternion[3]),
                ),
                scale=Vector3(x=size[0], y=size[1], z=size[2]),
                color=ColorRGBA(r=0.8, g=0.3, b=0.2, a=0.6), text=str(box.id),
            )
        )

    identity = Pose(orientation=Quaternion(w=1.0))
    if cm_positions is not None and len(cm_positions) >= 2:
        markers.append(
            Marker(
                header=header, ns="cm_path", id=0, type=Marker.LINE_STRIP, action=Marker.ADD, pose=identity,
                scale=Vector3(x=0.02), color=ColorRGBA(r=0.1, g=0.4, b=0.9, a=1.0), points=points(cm_positions),
            )
        )
    if via_positions is not None:
        for index, point in enumerate(points(via_positions)):
            markers.append(
                Marker(
                    header=header, ns="cm_vias", id=index, type=Marker.SPHERE, action=Marker.ADD,
                    pose=Pose(position=point, orientation=Quaternion(w=1.0)),
                    scale=Vector3(x=0.08, y=0.08, z=0.08), color=ColorRGBA(r=0.1, g=0.8, b=0.2, a=1.0),
                )
            )
    return MarkerArray(markers=markers)
