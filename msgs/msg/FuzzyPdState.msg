# Internal state of the rpp_controller's inverse-dynamics fuzzy-PD law, one sample per
# control step (topic: rpp_controller/fuzzy_state).
#
# The law, per joint i (e = q - q_d, de = dq - dq_d):
#   a_q    = ddq_d - KD_hat * de - KP_hat * e
#   effort = D(q) a_q + C(q, dq) dq + G(q)     (then clamped to the actuator limits)
# In "fuzzy_pd" mode the gains are scheduled by two fuzzy systems:
#   KP_hat = KP_base + KP_reg * dW1,   KD_hat = KD_base + KD_reg * dW2
# In "pd" mode KP_hat, KD_hat are the fixed gains and dW1 = dW2 = 0.
#
# Every array has one entry per joint, in the order of joint_names (match joints by
# name, never by position), and the same length as joint_names.

# Values of `mode`.
string MODE_PD="pd"
string MODE_FUZZY_PD="fuzzy_pd"

# header.stamp: the stamp of the joint state this step answered (plant time).
std_msgs/Header header

# Joint names, as in the URDF / parameter file (the RPP arm: revolute, prismatic, prismatic).
string[] joint_names

# Control mode: MODE_PD ("pd", fixed gains) or MODE_FUZZY_PD ("fuzzy_pd", fuzzy-scheduled gains).
string mode

# Scheduled proportional gain KP_hat used this step, per joint (1/s^2).
float64[] kp

# Scheduled derivative gain KD_hat used this step, per joint (1/s).
float64[] kd

# Fuzzy output dW1 (Delta W1) that schedules KP_hat, per joint (dimensionless; 0 in "pd" mode).
float64[] dw1

# Fuzzy output dW2 (Delta W2) that schedules KD_hat, per joint (dimensionless; 0 in "pd" mode).
float64[] dw2

# True where the joint's effort was clamped to its actuator limit this step.
bool[] saturated

# The law's effort before clamping, per joint: N*m for revolute joints, N for prismatic joints.
float64[] effort_unsaturated
