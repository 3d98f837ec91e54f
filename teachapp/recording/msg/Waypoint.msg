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

# The action at this pose (format version 3; a version 2 message ends above: no action).
string action                    # "" (a pose only), "gripper_close", "gripper_open", "wait",
                                 # "set_output"
float64 wait_s                   # wait: how long [s]
string output_target             # set_output: "tool" or "cabinet"
uint32 output_index              # set_output: the output number
bool output_value                # set_output: the value set
