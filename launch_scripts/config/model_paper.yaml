# RPP (cylindrical) arm parameters: the `paper` preset.
# Dynamics exactly as the paper's eqs. (7)-(9) print them (Mahmoodabadi & Ziaei 2019):
#   D = diag(Iyy + 2 Izz + (m1+m2+m3) d3^2, m2 + m3, m3),  C q' = (2 (m1+m2+m3) d3 d3' th1', 0, -(m1+m2+m3) d3 th1'^2)
# i.e. mu = m1 + m2 + m3, J0 = Iyy + 2 Izz, c3 = 0 (the arm's com offset below is ignored).
# Not physical (all three masses swing at radius d3), kept to reproduce the paper.
# The paper gives no masses or inertias; these are chosen for a small lab arm.
# Units: SI (m, kg, kg*m^2, rad, N, N*m, s). Inertias are principal moments about each
# link's centre of mass, in axes parallel to the base frame at theta1 = 0 (z vertical).
name: paper
formulation: paper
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
paper:
  iyy_kg_m2: 0.06
  izz_kg_m2: 0.02
