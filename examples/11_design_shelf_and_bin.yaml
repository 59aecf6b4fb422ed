schema: modman-design-task/1
# A high shelf and a low bin: the shelf goal is 1.568 m from the base. Each module adds at most
# its port-to-port reach (base 0.10, link A 0.35, link B 0.30, large 2-DOF 0.23, medium 0.20,
# small 0.16, the 1-DOF 111 0.14, gripper 0.16 m), so the best assembly with at most 6 joints
# (no 111) reaches no farther than 1.50 m: none reaches the shelf. With all four joint modules
# (7 DOF) the bound is 1.64 m, and the search finds 7-DOF assemblies that do both goals
# (modman.design.bounds.reach_by_dof computes the bound; examples/10_design.py prints it).
name: high shelf and low bin
base: {xyz: [0.0, 0.0, 0.0], rpy: [0.0, 0.0, 0.0]}
payload_kg: 0.3
inventory: {"000": 1, "211": 1, "221": 1, "231": 1, "111": 1, "002": 1, "005": 1, "004": 1}
goals:
  - {name: shelf, xyz: [0.35, 0.0, 1.528], axis: [0.0, 0.0, 1.0], tol_position: 0.002, tol_orientation: 0.02}
  - {name: bin, xyz: [0.45, 0.35, 0.25], axis: [0.0, 0.0, -1.0], tol_position: 0.002, tol_orientation: 0.02}
keep_out:
  - {name: floor, min: [-2.0, -2.0, -0.5], max: [2.0, 2.0, 0.0]}
search: {max_modules: 8, method: genetic, seed: 0, population: 40, generations: 20}
ik: {restarts: 8, max_iterations: 150}
