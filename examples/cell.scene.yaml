# A cluttered cell for examples/13_plan_around_obstacles.py and `modman plan path`: a table in
# front of the robot, a shelf board to its left, a post to its right (world frame, metres; all
# geometry OUR CHOICE). The robot's base stands at the origin.
schema: modman-scene/1
obstacles:
  - {name: table, type: box, min: [0.30, -0.60, -0.05], max: [0.90, 0.60, 0.10]}
  - {name: shelf, type: box, min: [-0.30, 0.40, 0.45], max: [0.30, 0.70, 0.47]}
  - {name: post, type: capsule, from: [-0.35, -0.35, 0.0], to: [-0.35, -0.35, 0.9], radius: 0.04}
