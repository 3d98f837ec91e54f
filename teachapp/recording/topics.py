"""The topics of a recording: names, ROS 2 types, QoS, frame names.

================================  =======================================  ======================
topic                             type                                     content
================================  =======================================  ======================
``/robot_description`` (latched)  ``std_msgs/msg/String``                  URDF
``/tf_static`` (latched)          ``tf2_msgs/msg/TFMessage``               fixed frames
``/tf``                           ``tf2_msgs/msg/TFMessage``               world → base, joints
``/joint_states``                 ``sensor_msgs/msg/JointState``           q, q̇ of the arm
``/odom``                         ``nav_msgs/msg/Odometry``                base pose and twist
``/wrench``                       ``geometry_msgs/msg/WrenchStamped``      operator wrench
``/teach/feedback_wrench``        ``geometry_msgs/msg/WrenchStamped``      haptic feedback
``/teach/state``                  ``teachapp_msgs/msg/ControllerState``    the rest of a tick
``/teach/waypoints``              ``teachapp_msgs/msg/Waypoint``           marked waypoints
``/teach/waypoint_removals``      ``teachapp_msgs/msg/WaypointRemoval``    withdrawn waypoints
``/teach/events``                 ``rcl_interfaces/msg/Log``               events
``/teach/markers``                ``visualization_msgs/msg/MarkerArray``   zones, forces, frames
================================  =======================================  ======================
"""

from __future__ import annotations

from dataclasses import dataclass

PROFILE = "ros2"
MESSAGE_ENCODING = "cdr"
SCHEMA_ENCODING = "ros2msg"

FRAME_WORLD = "world"
FRAME_BASE = "base"
FRAME_ARM_BASE = "arm_base"

TOPIC_ROBOT_DESCRIPTION = "/robot_description"
TOPIC_TF_STATIC = "/tf_static"
TOPIC_TF = "/tf"
TOPIC_JOINT_STATES = "/joint_states"
TOPIC_ODOM = "/odom"
TOPIC_WRENCH = "/wrench"
TOPIC_FEEDBACK_WRENCH = "/teach/feedback_wrench"
TOPIC_STATE = "/teach/state"
TOPIC_WAYPOINTS = "/teach/waypoints"
TOPIC_WAYPOINT_REMOVALS = "/teach/waypoint_removals"
TOPIC_EVENTS = "/teach/events"
TOPIC_MARKERS = "/teach/markers"


@dataclass(frozen=True)
class Topic:
    name: str
    type_name: str
    latched: bool = False


TOPICS: tuple[Topic, ...] = (
    Topic(TOPIC_ROBOT_DESCRIPTION, "std_msgs/msg/String", latched=True),
    Topic(TOPIC_TF_STATIC, "tf2_msgs/msg/TFMessage", latched=True),
    Topic(TOPIC_TF, "tf2_msgs/msg/TFMessage"),
    Topic(TOPIC_JOINT_STATES, "sensor_msgs/msg/JointState"),
    Topic(TOPIC_ODOM, "nav_msgs/msg/Odometry"),
    Topic(TOPIC_WRENCH, "geometry_msgs/msg/WrenchStamped"),
    Topic(TOPIC_FEEDBACK_WRENCH, "geometry_msgs/msg/WrenchStamped"),
    Topic(TOPIC_STATE, "teachapp_msgs/msg/ControllerState"),
    Topic(TOPIC_WAYPOINTS, "teachapp_msgs/msg/Waypoint"),
    Topic(TOPIC_WAYPOINT_REMOVALS, "teachapp_msgs/msg/WaypointRemoval"),
    Topic(TOPIC_EVENTS, "rcl_interfaces/msg/Log"),
    Topic(TOPIC_MARKERS, "visualization_msgs/msg/MarkerArray"),
)
TOPIC_BY_NAME: dict[str, Topic] = {t.name: t for t in TOPICS}
TICK_TOPICS: tuple[str, ...] = (
    TOPIC_TF,
    TOPIC_JOINT_STATES,
    TOPIC_ODOM,
    TOPIC_WRENCH,
    TOPIC_FEEDBACK_WRENCH,
    TOPIC_STATE,
)
"""The topics written once per recorded tick."""

# rmw enum values (rmw/types.h), as rosbag2 up to Iron writes them; later versions read them too.
_HISTORY_KEEP_LAST = 1
_RELIABILITY_RELIABLE = 1
_DURABILITY_TRANSIENT_LOCAL = 1
_DURABILITY_VOLATILE = 2
_LIVELINESS_AUTOMATIC = 1
_INFINITE_SEC = 2147483647
_INFINITE_NSEC = 4294967295


def qos_profiles_yaml(latched: bool) -> str:
    """The ``offered_qos_profiles`` string of a channel (rosbag2's YAML list of one profile).

    Latched topics (``/tf_static``, ``/robot_description``) are ``transient_local`` with depth 1,
    so a subscriber joining late gets them, as ``robot_state_publisher`` offers them; the others
    are reliable, volatile, depth 10.
    """
    durability = _DURABILITY_TRANSIENT_LOCAL if latched else _DURABILITY_VOLATILE
    depth = 1 if latched else 10
    duration = f"sec: {_INFINITE_SEC}\n    nsec: {_INFINITE_NSEC}"
    return (
        f"- history: {_HISTORY_KEEP_LAST}\n"
        f"  depth: {depth}\n"
        f"  reliability: {_RELIABILITY_RELIABLE}\n"
        f"  durability: {durability}\n"
        f"  deadline:\n    {duration}\n"
        f"  lifespan:\n    {duration}\n"
        f"  liveliness: {_LIVELINESS_AUTOMATIC}\n"
        f"  liveliness_lease_duration:\n    {duration}\n"
        "  avoid_ros_namespace_conventions: false\n"
    )
