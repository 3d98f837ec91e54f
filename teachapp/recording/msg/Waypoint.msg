# teachapp_msgs/msg/Waypoint: a waypoint the worker marked during a demonstration.

std_msgs/Header header           # stamp: when marked (control clock); frame_id: "arm_base"

uint32 index                     # 0-based, in the order marked
string label

float64[6] q                     # arm joint positions [rad], UR order and sign
geometry_msgs/Point tcp_position # TCP position in the arm base frame [m] (UR's TCP pose)
geometry_msgs/Vector3 tcp_rotvec # TCP orientation in the arm base frame, rotation vector [rad]

float64 base_x                   # base pose in the world frame: x [m]
float64 base_y                   # y [m]
float64 base_theta               # heading [rad]
