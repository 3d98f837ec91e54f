"""The standard ROS 2 message definitions a recording uses (ROS 2 Jazzy, as rosbag2 stores them).

One entry per type, its own fields only; :mod:`teachapp.recording.msgdefs` concatenates a type
with its dependencies. Generated from the Jazzy interface definitions; a test checks them
against an independent type store.
"""

from __future__ import annotations

STANDARD_MSGDEFS: dict[str, str] = {
    "builtin_interfaces/msg/Duration": ("int32 sec\nuint32 nanosec\n"),
    "builtin_interfaces/msg/Time": ("int32 sec\nuint32 nanosec\n"),
    "geometry_msgs/msg/Point": ("float64 x\nfloat64 y\nfloat64 z\n"),
    "geometry_msgs/msg/Pose": (
        "geometry_msgs/Point position\ngeometry_msgs/Quaternion orientation\n"
    ),
    "geometry_msgs/msg/PoseWithCovariance": ("geometry_msgs/Pose pose\nfloat64[36] covariance\n"),
    "geometry_msgs/msg/Quaternion": ("float64 x\nfloat64 y\nfloat64 z\nfloat64 w\n"),
    "geometry_msgs/msg/Transform": (
        "geometry_msgs/Vector3 translation\ngeometry_msgs/Quaternion rotation\n"
    ),
    "geometry_msgs/msg/TransformStamped": (
        "std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/Transform transform\n"
    ),
    "geometry_msgs/msg/Twist": ("geometry_msgs/Vector3 linear\ngeometry_msgs/Vector3 angular\n"),
    "geometry_msgs/msg/TwistWithCovariance": (
        "geometry_msgs/Twist twist\nfloat64[36] covariance\n"
    ),
    "geometry_msgs/msg/Vector3": ("float64 x\nfloat64 y\nfloat64 z\n"),
    "geometry_msgs/msg/Wrench": ("geometry_msgs/Vector3 force\ngeometry_msgs/Vector3 torque\n"),
    "geometry_msgs/msg/WrenchStamped": ("std_msgs/Header header\ngeometry_msgs/Wrench wrench\n"),
    "nav_msgs/msg/Odometry": (
        "std_msgs/Header header\n"
        "string child_frame_id\n"
        "geometry_msgs/PoseWithCovariance pose\n"
        "geometry_msgs/TwistWithCovariance twist\n"
    ),
    "rcl_interfaces/msg/Log": (
        "uint8 DEBUG=10\n"
        "uint8 INFO=20\n"
        "uint8 WARN=30\n"
        "uint8 ERROR=40\n"
        "uint8 FATAL=50\n"
        "builtin_interfaces/Time stamp\n"
        "uint8 level\n"
        "string name\n"
        "string msg\n"
        "string file\n"
        "string function\n"
        "uint32 line\n"
    ),
    "sensor_msgs/msg/CompressedImage": ("std_msgs/Header header\nstring format\nuint8[] data\n"),
    "sensor_msgs/msg/JointState": (
        "std_msgs/Header header\n"
        "string[] name\n"
        "float64[] position\n"
        "float64[] velocity\n"
        "float64[] effort\n"
    ),
    "std_msgs/msg/ColorRGBA": ("float32 r\nfloat32 g\nfloat32 b\nfloat32 a\n"),
    "std_msgs/msg/Header": ("builtin_interfaces/Time stamp\nstring frame_id\n"),
    "std_msgs/msg/String": ("string data\n"),
    "tf2_msgs/msg/TFMessage": ("geometry_msgs/TransformStamped[] transforms\n"),
    "visualization_msgs/msg/Marker": (
        "int32 ARROW=0\n"
        "int32 CUBE=1\n"
        "int32 SPHERE=2\n"
        "int32 CYLINDER=3\n"
        "int32 LINE_STRIP=4\n"
        "int32 LINE_LIST=5\n"
        "int32 CUBE_LIST=6\n"
        "int32 SPHERE_LIST=7\n"
        "int32 POINTS=8\n"
        "int32 TEXT_VIEW_FACING=9\n"
        "int32 MESH_RESOURCE=10\n"
        "int32 TRIANGLE_LIST=11\n"
        "int32 ARROW_STRIP=12\n"
        "int32 ADD=0\n"
        "int32 MODIFY=0\n"
        "int32 DELETE=2\n"
        "int32 DELETEALL=3\n"
        "std_msgs/Header header\n"
        "string ns\n"
        "int32 id\n"
        "int32 type\n"
        "int32 action\n"
        "geometry_msgs/Pose pose\n"
        "geometry_msgs/Vector3 scale\n"
        "std_msgs/ColorRGBA color\n"
        "builtin_interfaces/Duration lifetime\n"
        "bool frame_locked\n"
        "geometry_msgs/Point[] points\n"
        "std_msgs/ColorRGBA[] colors\n"
        "string texture_resource\n"
        "sensor_msgs/CompressedImage texture\n"
        "visualization_msgs/UVCoordinate[] uv_coordinates\n"
        "string text\n"
        "string mesh_resource\n"
        "visualization_msgs/MeshFile mesh_file\n"
        "bool mesh_use_embedded_materials\n"
    ),
    "visualization_msgs/msg/MarkerArray": ("visualization_msgs/Marker[] markers\n"),
    "visualization_msgs/msg/MeshFile": ("string filename\nuint8[] data\n"),
    "visualization_msgs/msg/UVCoordinate": ("float32 u\nfloat32 v\n"),
}
