schema: modman-design-task/1
# A high shelf and a low bin: the shelf goal is 1.47 m from the base's port. Every module of the
# inventory adds at most its port-to-port length (plus the tool length) to the reach, and without
# the 1-DOF module 111 (0.14 m) the longest arm is 0.23 + 0.20 + 0.16 + 0.35 + 0.30 + 0.16 = 1.40 m:
# no assembly of 6 DOF or fewer reaches the shelf, and only the one that uses all four joint
# modules (7 DOF, 1.54 m) can.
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
