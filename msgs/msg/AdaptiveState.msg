# Parameter estimates of the rpp_controller's adaptive (Slotine-Li) law, published while
# its mode is "adaptive" (topic: rpp_controller/adaptive_state, every
# state_publish_every-th control step, like fuzzy_state).
#
# The arm's dynamics are linear in eight parameters theta:
#   D(q) a + C(q, dq) v + G(q) + b = Y(q, dq, v, a) theta
# and the law, per step (e = q - q_d, de = dq - dq_d, s = de + Lambda e):
#   effort = Y(q, dq, dq_d - Lambda e, ddq_d - Lambda de) theta_hat - K_D s
#   d(theta_hat)/dt = -Gamma Y^T s, projected onto the box [lower, upper].
# The estimates start at the controller's model (initial), biases 0.
#
# names, estimates, lower, upper and initial have one entry per parameter (8), in the
# order of names (match parameters by name, never by position):
#   j_a_kg_m2        inertia about the vertical axis with the reach at d3 = 0 (kg*m^2)
#   h_kg_m           first moment of the swinging mass about the d3 point (kg*m)
#   mu_kg            mass swinging at radius d3 + c3 (kg)
#   m_lift_kg        mass lifted by joint 2 (kg)
#   m_rad_kg         mass moved by joint 3 (kg)
#   bias_theta1_n_m  constant effort joint 1 must supply beyond the model (N*m)
#   bias_d2_n        the same for joint 2 (N)
#   bias_d3_n        the same for joint 3 (N)
# The unit is the suffix of each name.

# header.stamp: the stamp of the joint state this step answered (plant time).
std_msgs/Header header

# Names of the estimated parameters (with their unit as suffix).
string[] names

# The estimates theta_hat after this step's update (what the next step uses).
float64[] estimates

# Lower bounds of the projection box (adaptive.theta_min).
float64[] lower

# Upper bounds of the projection box (adaptive.theta_max).
float64[] upper

# The controller model's values: the initial estimates (biases 0).
float64[] initial

# Joint names, as in the URDF / parameter file, for `sliding`.
string[] joint_names

# The sliding variable s = de + Lambda e per joint, in the order of joint_names
# (rad/s for revolute joints, m/s for prismatic joints): what drives the adaptation.
float64[] sliding
