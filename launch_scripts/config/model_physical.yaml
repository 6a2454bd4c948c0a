# RPP (cylindrical) arm parameters: the `physical` preset.
# Dynamics from the Lagrangian of rigid links (see docs/model.md):
#   D = diag(J0 + m3 r^2, m2 + m3, m3),  r = d3 + c3,  J0 = I1zz + I2zz + I3zz,  G = (0, (m2+m3) g, 0)
# The paper gives no masses or inertias; these are chosen for a small lab arm.
# Units: SI (m, kg, kg*m^2, rad, N, N*m, s). Inertias are principal moments about each
# link's centre of mass, in axes parallel to the base frame at theta1 = 0 (z vertical).
name: physical
formulation: physical
gravity_m_s2: 9.81
base_height_m: 0.5
joints:
  - name: theta1
    kind: revolute
    position_min: -3.14159
    position_max: 3.14159
    velocity_max: 3.0
    effort_max: 60.0
  - name: d2
    kind: prismatic
    position_min: 0.0
    position_max: 1.0
    velocity_max: 1.5
    effort_max: 200.0
  - name: d3
    kind: prismatic
    position_min: 0.25
    position_max: 1.2
    velocity_max: 1.5
    effort_max: 100.0
links:
  - name: column
    mass_kg: 5.0
    com_m: [0.0, 0.0, 0.25]
    inertia_kg_m2: [0.11, 0.11, 0.02]
  - name: carriage
    mass_kg: 3.0
    com_m: [0.0, 0.0, 0.0]
    inertia_kg_m2: [0.015, 0.015, 0.02]
  - name: arm
    mass_kg: 2.0
    # the arm's centre of mass sits 0.2 m behind the tool point along the reach axis
    com_m: [0.0, -0.2, 0.0]
    inertia_kg_m2: [0.06, 0.002, 0.06]
