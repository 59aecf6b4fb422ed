schema: modman-design-task/1
# Pick from a table and place into a tray beside it, gripper pointing down (free to roll about its
# axis: "axis" goals constrain five of six directions, so five joints can suffice).
name: table pick and place
base: {xyz: [0.0, 0.0, 0.0], rpy: [0.0, 0.0, 0.0]}
payload_kg: 0.5
inventory: {"000": 1, "211": 1, "221": 1, "231": 1, "111": 1, "002": 1, "005": 1, "004": 1}
goals:
  - {name: pick, xyz: [0.45, 0.20, 0.25], axis: [0.0, 0.0, -1.0], tol_position: 0.002, tol_orientation: 0.02}
  - {name: place, xyz: [0.30, -0.40, 0.30], axis: [0.0, 0.0, -1.0], tol_position: 0.002, tol_orientation: 0.02}
keep_out:
  - {name: table, min: [0.2, -0.7, -0.8], max: [0.9, 0.7, 0.1]}
search: {max_modules: 7, method: genetic, seed: 0, population: 40, generations: 15}
ik: {restarts: 8, max_iterations: 150}
