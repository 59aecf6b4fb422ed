schema: modman-catalog/1
# Test catalog for modman's own tests: arbitrary geometry chosen so convention mistakes show up.
# Covers prismatic joints, tilted and offset axes, a base with a joint and two ports, three-port
# modules with joints on the shared part and on single branches, and a module whose branch
# crosses two joints against their parent -> child direction.
modules:
  "900":
    name: turntable_base
    kind: base
    mass: 5.0
    links: [ground, plate]
    joints:
      - {name: yaw, type: revolute, parent: ground, child: plate, axis: [0.0, 0.0, 1.0], point: [0.03, -0.02, 0.0],
         limits: {lower: -3.0, upper: 3.0, velocity: 2.0, effort: 80.0}}
    ports:
      - {name: top, link: plate, xyz: [0.0, 0.0, 0.15], rpy: [0.0, 0.0, 0.3]}
      - {name: side, link: ground, xyz: [0.25, 0.0, 0.05], rpy: [0.0, 1.5707963267948966, 0.0]}
  "901":
    name: skew_revolute
    kind: joint
    mass: 1.5
    links: [a, b]
    joints:
      - {name: r, type: revolute, parent: a, child: b, axis: [0.48, 0.6, 0.64], point: [0.02, -0.01, 0.05],
         limits: {lower: -2.5, upper: 2.5, velocity: 3.0, effort: 30.0}}
    ports:
      - {name: p0, link: a, xyz: [0.0, 0.0, 0.0], rpy: [3.141592653589793, 0.0, 0.0]}
      - {name: p1, link: b, xyz: [0.01, 0.03, 0.17], rpy: [0.2, -0.1, 0.9]}
  "902":
    name: slider
    kind: joint
    mass: 2.0
    links: [rail, cart]
    joints:
      - {name: s, type: prismatic, parent: rail, child: cart, axis: [0.0, 0.6, 0.8],
         limits: {lower: -0.05, upper: 0.2, velocity: 0.5, effort: 200.0}}
    ports:
      - {name: p0, link: rail, xyz: [0.0, 0.0, 0.0], rpy: [3.141592653589793, 0.0, 0.0]}
      - {name: p1, link: cart, xyz: [0.0, 0.04, 0.12], rpy: [0.0, 0.3, 0.0]}
  "903":
    name: wrist_chain
    kind: joint
    mass: 3.0
    # link tree: l0 -> l1 (j_a) -> l2 (j_b) -> l3 (j_c); port 0 on l1 so a branch from port 0 to
    # port 1 (on l0) crosses j_a backwards, and to port 2 (on l3) crosses j_b, j_c forwards.
    links: [l0, l1, l2, l3]
    joints:
      - {name: j_a, type: revolute, parent: l0, child: l1, axis: [0.0, 1.0, 0.0], point: [0.0, 0.0, 0.05],
         limits: {lower: -2.0, upper: 2.0, velocity: 3.0, effort: 50.0}}
      - {name: j_b, type: revolute, parent: l1, child: l2, axis: [1.0, 0.0, 0.0], point: [0.0, 0.02, 0.12],
         limits: {lower: -2.0, upper: 2.0, velocity: 3.0, effort: 50.0}}
      - {name: j_c, type: prismatic, parent: l2, child: l3, axis: [0.0, 0.0, 1.0],
         limits: {lower: 0.0, upper: 0.1, velocity: 0.3, effort: 100.0}}
    ports:
      - {name: p0, link: l1, xyz: [0.0, -0.06, 0.08], rpy: [1.5707963267948966, 0.0, 0.0]}
      - {name: p1, link: l0, xyz: [0.0, 0.0, 0.0], rpy: [3.141592653589793, 0.0, 0.0]}
      - {name: p2, link: l3, xyz: [0.01, 0.0, 0.2], rpy: [0.0, 0.0, -0.4]}
  "904":
    name: y_splitter
    kind: link
    mass: 1.2
    links: [hub]
    ports:
      - {name: p0, link: hub, xyz: [0.0, 0.0, 0.0], rpy: [3.141592653589793, 0.0, 0.0]}
      - {name: p1, link: hub, xyz: [0.08, 0.0, 0.1], rpy: [0.0, 0.7, 0.0]}
      - {name: p2, link: hub, xyz: [-0.08, 0.0, 0.1], rpy: [0.0, -0.7, 0.1]}
  "905":
    name: forked_joint
    kind: joint
    mass: 2.5
    # a joint on the shared part (j0) and one on each arm of the fork (j1 toward p1, j2 toward p2)
    links: [root, mid, arm1, arm2]
    joints:
      - {name: j0, type: revolute, parent: root, child: mid, axis: [0.0, 0.0, 1.0], point: [0.0, 0.0, 0.0],
         limits: {lower: -3.0, upper: 3.0, velocity: 3.0, effort: 40.0}}
      - {name: j1, type: revolute, parent: mid, child: arm1, axis: [0.0, 1.0, 0.0], point: [0.05, 0.0, 0.08],
         limits: {lower: -1.5, upper: 1.5, velocity: 3.0, effort: 40.0}}
      - {name: j2, type: prismatic, parent: mid, child: arm2, axis: [-1.0, 0.0, 0.0],
         limits: {lower: 0.0, upper: 0.08, velocity: 0.2, effort: 90.0}}
    ports:
      - {name: p0, link: root, xyz: [0.0, 0.0, 0.0], rpy: [3.141592653589793, 0.0, 0.0]}
      - {name: p1, link: arm1, xyz: [0.1, 0.0, 0.12], rpy: [0.0, 1.5707963267948966, 0.0]}
      - {name: p2, link: arm2, xyz: [-0.1, 0.0, 0.12], rpy: [0.0, -1.5707963267948966, 0.0]}
  "906":
    name: plain_link
    kind: link
    mass: 0.8
    links: [tube]
    ports:
      - {name: p0, link: tube, xyz: [0.0, 0.0, 0.0], rpy: [3.141592653589793, 0.0, 0.0]}
      - {name: p1, link: tube, xyz: [0.0, 0.0, 0.25], rpy: [0.0, 0.0, 0.0]}
  "907":
    name: tool_with_roll
    kind: end_effector
    mass: 0.6
    links: [mount, spindle]
    joints:
      - {name: roll, type: revolute, parent: mount, child: spindle, axis: [0.0, 0.0, 1.0], point: [0.0, 0.01, 0.0],
         limits: {lower: -3.1, upper: 3.1, velocity: 6.0, effort: 5.0}}
    ports:
      - {name: p0, link: mount, xyz: [0.0, 0.0, 0.0], rpy: [3.141592653589793, 0.0, 0.0]}
    tcp: {name: tcp, link: spindle, xyz: [0.0, 0.0, 0.11], rpy: [0.0, 0.0, 0.5]}
  "908":
    name: stub_tool
    kind: end_effector
    links: [tip]
    ports:
      - {name: p0, link: tip, xyz: [0.0, 0.0, 0.0], rpy: [3.141592653589793, 0.0, 0.0]}
  # A planar two-link arm for closed-form checks: two z-axis revolute joints, links 0.4 and 0.3 m.
  "910":
    name: planar_base
    kind: base
    links: [ground]
    ports:
      - {name: top, link: ground, xyz: [0.0, 0.0, 0.0], rpy: [0.0, 0.0, 0.0]}
  "911":
    name: planar_2r
    kind: joint
    mass: 1.0
    links: [l0, l1, l2]
    joints:
      - {name: q1, type: revolute, parent: l0, child: l1, axis: [0.0, 0.0, 1.0], point: [0.0, 0.0, 0.0],
         limits: {lower: -3.141592653589793, upper: 3.141592653589793, velocity: 2.0, effort: 10.0}}
      - {name: q2, type: revolute, parent: l1, child: l2, axis: [0.0, 0.0, 1.0], point: [0.4, 0.0, 0.0],
         limits: {lower: -3.141592653589793, upper: 3.141592653589793, velocity: 2.0, effort: 10.0}}
    ports:
      - {name: p0, link: l0, xyz: [0.0, 0.0, 0.0], rpy: [3.141592653589793, 0.0, 0.0]}
      - {name: p1, link: l2, xyz: [0.7, 0.0, 0.0], rpy: [0.0, 0.0, 0.0]}
