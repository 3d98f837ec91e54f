# teachapp_msgs/msg/ControllerState: what the hand-guidance controller saw and did in one tick.
# Every field of a teachapp TickRecord that the standard messages of a recording do not carry.
# Vectors are in the base frame (frame_id "base"); wrenches are force [N] then torque [N m],
# the torque about the EE point.

std_msgs/Header header

string mode                      # zone mode: "ur", "pull" or "push"
float64 r                        # horizontal distance of the EE from the arm base [m]
float64 beta                     # angle of the EE about the arm base, in the base frame [rad]
float64 f_radial                 # radial part of the horizontal operator force f_r [N]
float64 f_mir                    # force projected to the base F_mir [N]
float64 tau_mir                  # torque projected to the base tau_mir [N m]

bool elbow_guard_active
bool wrist_guard_active
bool shoulder_guard_active
float64 elbow                    # |sin q3| [-]
float64 wrist                    # |sin q5| [-]
float64 shoulder                 # shoulder metric S [m]
float64 det_j                    # det J of the flange Jacobian [m^3]

bool protective_stop             # the robot is in a protective stop
string fault                     # active safety fault, "" when none

float64[6] qd_cmd                # joint velocities the controller asked for, before limits [rad/s]
float64 base_theta               # base heading, not wrapped (/odom carries it modulo 2 pi) [rad]
geometry_msgs/Pose tcp_pose      # TCP pose in the world frame [m]

geometry_msgs/Wrench spring_wrench    # virtual spring wrench (Eq. 10)
geometry_msgs/Wrench elbow_wrench     # elbow guard wrench (Eq. 11-12)
geometry_msgs/Wrench wrist_wrench     # wrist guard wrench (Eq. 13-21)
geometry_msgs/Wrench shoulder_wrench  # shoulder guard wrench (teachapp extension)

bool gripper_closed              # the gripper is closed (format version 3; absent before: open)
