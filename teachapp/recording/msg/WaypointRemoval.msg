# teachapp_msgs/msg/WaypointRemoval: the worker withdrew a waypoint. The recording keeps the
# waypoint's own message on /teach/waypoints; from this stamp on it no longer counts.

std_msgs/Header header           # stamp: when withdrawn (control clock); frame_id: "arm_base"

uint32 index                     # the Waypoint.index withdrawn
