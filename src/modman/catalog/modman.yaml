schema: modman-catalog/1
# The built-in ModMan module family (Yun et al., "ModMan: An Advanced Reconfigurable Manipulator
# System ...", Table 2 and section II).
#
# FROM THE PAPER: the seven module IDs of Fig. 8's example code (000 base, 001 dummy end
# effector, 002 link A, 005 link B, 211 large type A, 222 medium type B, 231 small type A) and
# the kinds of the modules; the 2-DOF joint masses (5.36 / 4.45 / 3.7 kg), the link A / B masses
# (3.88 / 3.4 kg), and Table 2's motors, gear ratio 1:100, rated / peak torque (93.9 / 157,
# 41.5 / 82, 22.3 / 54 Nm), rated speed and encoder data (the `actuator` entries; joint `velocity`
# = rated speed in rad/s at the link, joint `effort` = rated torque). The peak torque is Table 2's
# 157 Nm for the large size; the 160 Nm of section II-A is the connector's FEM load, not a rating.
# The 1-DOF module's joint unit is the large one (section II-B), so it carries the large data.
#
# OUR CHOICE (not in the paper): the IDs 003 (torso), 004 (gripper) and 111 (1-DOF module) are our
# numbering; 212 (large B), 221 (medium A) and 232 (small B) are inferred from the pattern "2st"
# (s = size, t = type) of the three 2-DOF IDs the paper shows. The supply voltage 48 V is the
# connector's power rail (Table 1); the `pid` gains are ours (below).
#
# ESTIMATES (not in the paper): all geometry (port frames, joint axes, offsets, the capsule
# geometry), the joint position limits, and the masses of the base (000), dummy end effector (001),
# torso (003), gripper (004) and 1-DOF module (111). They were chosen from the proportions of
# Figs. 4-6 so that the paper's example code gives a usable 6-DOF arm.
#
# Conventions: the module frame is links[0] at zero configuration; port 0 is proximal (its z, the
# outward normal, points down -z) and port 1 distal (+z); torso ports are 0 base, 1 right arm,
# 2 left arm. Type "A" 2-DOF modules roll about the module axis (z) and then pitch about y;
# type "B" modules pitch about y and then about x, the two axes offset along z.
# `geometry` lists cylinders (module frame, zero configuration) per link element: used for meshes,
# collision capsules and inertia estimates. The keys of every entry are checked when the catalog
# loads (modman.catalog.loader's schema); free-form data goes under a module's `extra` mapping.

modules:
  "000":
    name: base_link
    kind: base
    mass: 8.0
    links: [plate]
    ports:
      - {name: top, link: plate, xyz: [0.0, 0.0, 0.1], rpy: [0.0, 0.0, 0.0]}
    geometry:
      plate: [{type: cylinder, from: [0.0, 0.0, 0.0], to: [0.0, 0.0, 0.1], radius: 0.1}]

  "001":
    name: dummy_end_effector
    kind: end_effector
    mass: 0.2
    links: [tip]
    ports:
      - {name: mount, link: tip, xyz: [0.0, 0.0, 0.0], rpy: [3.141592653589793, 0.0, 0.0]}
    tcp: {name: tcp, link: tip, xyz: [0.0, 0.0, 0.04], rpy: [0.0, 0.0, 0.0]}
    geometry:
      tip: [{type: cylinder, from: [0.0, 0.0, 0.0], to: [0.0, 0.0, 0.04], radius: 0.04}]

  "002":
    name: link_a
    kind: link
    mass: 3.88
    links: [tube]
    ports:
      - {name: proximal, link: tube, xyz: [0.0, 0.0, 0.0], rpy: [3.141592653589793, 0.0, 0.0]}
      - {name: distal, link: tube, xyz: [0.0, 0.0, 0.35], rpy: [0.0, 0.0, 0.0]}
    geometry:
      tube: [{type: cylinder, from: [0.0, 0.0, 0.0], to: [0.0, 0.0, 0.35], radius: 0.055}]

  "003":
    name: torso
    kind: link
    mass: 10.0
    links: [body]
    ports:
      - {name: base, link: body, xyz: [0.0, 0.0, 0.0], rpy: [3.141592653589793, 0.0, 0.0]}
      - {name: right, link: body, xyz: [0.0, -0.18, 0.4], rpy: [1.5707963267948966, 0.0, 0.0]}
      - {name: left, link: body, xyz: [0.0, 0.18, 0.4], rpy: [-1.5707963267948966, 0.0, 0.0]}
    geometry:
      body:
        - {type: cylinder, from: [0.0, 0.0, 0.0], to: [0.0, 0.0, 0.46], radius: 0.08}
        - {type: cylinder, from: [0.0, -0.18, 0.4], to: [0.0, 0.18, 0.4], radius: 0.07}

  "004":
    name: gripper
    kind: end_effector
    mass: 1.5
    links: [palm]
    ports:
      - {name: mount, link: palm, xyz: [0.0, 0.0, 0.0], rpy: [3.141592653589793, 0.0, 0.0]}
    tcp: {name: tcp, link: palm, xyz: [0.0, 0.0, 0.16], rpy: [0.0, 0.0, 0.0]}
    geometry:                  # the palm; the jaws are the gripper's own bodies (below)
      palm:
        - {type: cylinder, from: [0.0, 0.0, 0.0], to: [0.0, 0.0, 0.08], radius: 0.05}
    # The mechanism of section II-C / Fig. 5: two parallel jaws coupled to one actuator (jaw_right
    # mimics jaw_left), a series spring between the actuator and the jaws whose deflection gives
    # the grip force. Jaw travel q is measured from the closed position: the opening is 2 q.
    # Not joints of the arm's model (modman.model.Model.grippers, not Model.joints).
    # OUR ESTIMATES (the paper gives none of these numbers): 0..40 mm travel per jaw (0..80 mm
    # opening, for the 20-70 mm objects an SR300 sees well at 0.2-0.5 m), 50 mm/s per jaw, 40 N
    # per jaw, 50 g per jaw, spring 4000 N/m (10 mm deflection at 40 N), deflection sensor 5 um
    # steps (0.02 N) with 2 um noise, drive encoder 1 um steps, rubber pads 24 x 6 x 50 mm with
    # friction 1.0 (sliding), 0.005 m (torsional), 1e-4 m (rolling).
    # OUR CHOICE: condim 4 (torsional friction keeps a held object from turning about the jaw
    # axis); solref/solimp as stiff as a 0.5 ms step allows (pad penetration about 1 um at 40 N).
    gripper:
      link: palm
      center: [0.0, 0.0, 0.16]           # the grasp centre: the TCP, between the pads' faces
      jaws:
        - {name: jaw_left, axis: [0.0, 1.0, 0.0],
           limits: {lower: 0.0, upper: 0.04, velocity: 0.05, effort: 40.0}}
        - {name: jaw_right, axis: [0.0, -1.0, 0.0], limits: {lower: 0.0, upper: 0.04},
           mimic: {joint: jaw_left, multiplier: 1.0, offset: 0.0}}
      jaw_mass: 0.05
      pad: {half_size: [0.012, 0.003, 0.025], friction: [1.0, 0.005, 0.0001], condim: 4,
            solref: [0.001, 1.0], solimp: [0.99, 0.999, 0.001]}
      finger: {thickness: 0.008, base: 0.08}
      spring: {stiffness: 4000.0}
      sensor: {resolution: 5.0e-6, noise: 2.0e-6, drive_resolution: 1.0e-6}

  "005":
    name: link_b
    kind: link
    mass: 3.4
    links: [tube]
    ports:
      - {name: proximal, link: tube, xyz: [0.0, 0.0, 0.0], rpy: [3.141592653589793, 0.0, 0.0]}
      - {name: distal, link: tube, xyz: [0.0, 0.0, 0.3], rpy: [0.0, 0.0, 0.0]}
    geometry:
      tube: [{type: cylinder, from: [0.0, 0.0, 0.0], to: [0.0, 0.0, 0.3], radius: 0.05}]

  "111":
    name: joint_1dof_large
    kind: joint
    mass: 2.9
    links: [housing, flange]
    joints:
      - {name: j1, type: revolute, parent: housing, child: flange, axis: [0.0, 0.0, 1.0], point: [0.0, 0.0, 0.0],
         limits: {lower: -3.0543, upper: 3.0543, velocity: 4.4255, effort: 93.9}}
    ports:
      - {name: proximal, link: housing, xyz: [0.0, 0.0, 0.0], rpy: [3.141592653589793, 0.0, 0.0]}
      - {name: distal, link: flange, xyz: [0.0, 0.0, 0.14], rpy: [0.0, 0.0, 0.0]}
    actuator: &large {size: large, motor: TBMS-7615A, gear_ratio: 100, rated_torque: 93.9, peak_torque: 157.0,
                      rated_speed_rpm: 42.26, encoder_bits: 19, resolution_deg: 0.002, supply_voltage: 48.0}
    # PID gains per module size (modman.control): duty per rad, per rad s, duty s per rad; tuned in
    # simulation for 60 rad/s bandwidth (our estimate, not in the paper).
    pid: &pid_large {kp: 18.0, ki: 220.0, kd: 0.43, i_limit: 0.3, d_cutoff_hz: 50.0}
    geometry:
      housing: [{type: cylinder, from: [0.0, 0.0, 0.0], to: [0.0, 0.0, 0.1], radius: 0.065}]
      flange: [{type: cylinder, from: [0.0, 0.0, 0.1], to: [0.0, 0.0, 0.14], radius: 0.06}]

  # --- 2-DOF joints "2st": s = size (1 large, 2 medium, 3 small), t = type (1 A, 2 B) -------------
  "211":
    name: joint_large_a
    kind: joint
    mass: 5.36
    links: [l0, l1, l2]
    joints:
      - {name: j1, type: revolute, parent: l0, child: l1, axis: [0.0, 0.0, 1.0], point: [0.0, 0.0, 0.0],
         limits: {lower: -3.0543, upper: 3.0543, velocity: 4.4255, effort: 93.9}}
      - {name: j2, type: revolute, parent: l1, child: l2, axis: [0.0, 1.0, 0.0], point: [0.0, 0.0, 0.15],
         limits: {lower: -2.0944, upper: 2.0944, velocity: 4.4255, effort: 93.9}}
    ports:
      - {name: proximal, link: l0, xyz: [0.0, 0.0, 0.0], rpy: [3.141592653589793, 0.0, 0.0]}
      - {name: distal, link: l2, xyz: [0.0, 0.0, 0.23], rpy: [0.0, 0.0, 0.0]}
    actuator: *large
    pid: *pid_large
    geometry:
      l0: [{type: cylinder, from: [0.0, 0.0, 0.0], to: [0.0, 0.0, 0.07], radius: 0.065}]
      l1:
        - {type: cylinder, from: [0.0, 0.0, 0.07], to: [0.0, 0.0, 0.15], radius: 0.065}
        - {type: cylinder, from: [0.0, -0.075, 0.15], to: [0.0, 0.075, 0.15], radius: 0.065}
      l2: [{type: cylinder, from: [0.0, 0.0, 0.15], to: [0.0, 0.0, 0.23], radius: 0.055}]

  "212":
    name: joint_large_b
    kind: joint
    mass: 5.36
    links: [l0, l1, l2]
    joints:
      - {name: j1, type: revolute, parent: l0, child: l1, axis: [0.0, 1.0, 0.0], point: [0.0, 0.0, 0.09],
         limits: {lower: -2.0944, upper: 2.0944, velocity: 4.4255, effort: 93.9}}
      - {name: j2, type: revolute, parent: l1, child: l2, axis: [1.0, 0.0, 0.0], point: [0.0, 0.0, 0.19],
         limits: {lower: -2.0944, upper: 2.0944, velocity: 4.4255, effort: 93.9}}
    ports:
      - {name: proximal, link: l0, xyz: [0.0, 0.0, 0.0], rpy: [3.141592653589793, 0.0, 0.0]}
      - {name: distal, link: l2, xyz: [0.0, 0.0, 0.26], rpy: [0.0, 0.0, 0.0]}
    actuator: *large
    pid: *pid_large
    geometry:
      l0:
        - {type: cylinder, from: [0.0, 0.0, 0.0], to: [0.0, 0.0, 0.09], radius: 0.065}
        - {type: cylinder, from: [0.0, -0.075, 0.09], to: [0.0, 0.075, 0.09], radius: 0.065}
      l1:
        - {type: cylinder, from: [0.0, 0.0, 0.09], to: [0.0, 0.0, 0.19], radius: 0.06}
        - {type: cylinder, from: [-0.075, 0.0, 0.19], to: [0.075, 0.0, 0.19], radius: 0.065}
      l2: [{type: cylinder, from: [0.0, 0.0, 0.19], to: [0.0, 0.0, 0.26], radius: 0.055}]

  "221":
    name: joint_medium_a
    kind: joint
    mass: 4.45
    links: [l0, l1, l2]
    joints:
      - {name: j1, type: revolute, parent: l0, child: l1, axis: [0.0, 0.0, 1.0], point: [0.0, 0.0, 0.0],
         limits: {lower: -3.0543, upper: 3.0543, velocity: 5.6758, effort: 41.5}}
      - {name: j2, type: revolute, parent: l1, child: l2, axis: [0.0, 1.0, 0.0], point: [0.0, 0.0, 0.13],
         limits: {lower: -2.0944, upper: 2.0944, velocity: 5.6758, effort: 41.5}}
    ports:
      - {name: proximal, link: l0, xyz: [0.0, 0.0, 0.0], rpy: [3.141592653589793, 0.0, 0.0]}
      - {name: distal, link: l2, xyz: [0.0, 0.0, 0.2], rpy: [0.0, 0.0, 0.0]}
    actuator: &medium {size: medium, motor: TBMS-6013A, gear_ratio: 100, rated_torque: 41.5, peak_torque: 82.0,
                       rated_speed_rpm: 54.2, encoder_bits: 19, resolution_deg: 0.002, supply_voltage: 48.0}
    pid: &pid_medium {kp: 17.0, ki: 210.0, kd: 0.44, i_limit: 0.3, d_cutoff_hz: 50.0}
    geometry:
      l0: [{type: cylinder, from: [0.0, 0.0, 0.0], to: [0.0, 0.0, 0.06], radius: 0.055}]
      l1:
        - {type: cylinder, from: [0.0, 0.0, 0.06], to: [0.0, 0.0, 0.13], radius: 0.055}
        - {type: cylinder, from: [0.0, -0.065, 0.13], to: [0.0, 0.065, 0.13], radius: 0.055}
      l2: [{type: cylinder, from: [0.0, 0.0, 0.13], to: [0.0, 0.0, 0.2], radius: 0.047}]

  "222":
    name: joint_medium_b
    kind: joint
    mass: 4.45
    links: [l0, l1, l2]
    joints:
      - {name: j1, type: revolute, parent: l0, child: l1, axis: [0.0, 1.0, 0.0], point: [0.0, 0.0, 0.08],
         limits: {lower: -2.0944, upper: 2.0944, velocity: 5.6758, effort: 41.5}}
      - {name: j2, type: revolute, parent: l1, child: l2, axis: [1.0, 0.0, 0.0], point: [0.0, 0.0, 0.165],
         limits: {lower: -2.0944, upper: 2.0944, velocity: 5.6758, effort: 41.5}}
    ports:
      - {name: proximal, link: l0, xyz: [0.0, 0.0, 0.0], rpy: [3.141592653589793, 0.0, 0.0]}
      - {name: distal, link: l2, xyz: [0.0, 0.0, 0.225], rpy: [0.0, 0.0, 0.0]}
    actuator: *medium
    pid: *pid_medium
    geometry:
      l0:
        - {type: cylinder, from: [0.0, 0.0, 0.0], to: [0.0, 0.0, 0.08], radius: 0.055}
        - {type: cylinder, from: [0.0, -0.065, 0.08], to: [0.0, 0.065, 0.08], radius: 0.055}
      l1:
        - {type: cylinder, from: [0.0, 0.0, 0.08], to: [0.0, 0.0, 0.165], radius: 0.05}
        - {type: cylinder, from: [-0.065, 0.0, 0.165], to: [0.065, 0.0, 0.165], radius: 0.055}
      l2: [{type: cylinder, from: [0.0, 0.0, 0.165], to: [0.0, 0.0, 0.225], radius: 0.047}]

  "231":
    name: joint_small_a
    kind: joint
    mass: 3.7
    links: [l0, l1, l2]
    joints:
      - {name: j1, type: revolute, parent: l0, child: l1, axis: [0.0, 0.0, 1.0], point: [0.0, 0.0, 0.0],
         limits: {lower: -3.0543, upper: 3.0543, velocity: 10.8353, effort: 22.3}}
      - {name: j2, type: revolute, parent: l1, child: l2, axis: [0.0, 1.0, 0.0], point: [0.0, 0.0, 0.105],
         limits: {lower: -2.0944, upper: 2.0944, velocity: 10.8353, effort: 22.3}}
    ports:
      - {name: proximal, link: l0, xyz: [0.0, 0.0, 0.0], rpy: [3.141592653589793, 0.0, 0.0]}
      - {name: distal, link: l2, xyz: [0.0, 0.0, 0.16], rpy: [0.0, 0.0, 0.0]}
    actuator: &small {size: small, motor: RBE-01211A, gear_ratio: 100, rated_torque: 22.3, peak_torque: 54.0,
                      rated_speed_rpm: 103.47, encoder_bits: 19, resolution_deg: 0.002, supply_voltage: 48.0}
    pid: &pid_small {kp: 9.7, ki: 115.0, kd: 0.25, i_limit: 0.3, d_cutoff_hz: 50.0}
    geometry:
      l0: [{type: cylinder, from: [0.0, 0.0, 0.0], to: [0.0, 0.0, 0.05], radius: 0.045}]
      l1:
        - {type: cylinder, from: [0.0, 0.0, 0.05], to: [0.0, 0.0, 0.105], radius: 0.045}
        - {type: cylinder, from: [0.0, -0.055, 0.105], to: [0.0, 0.055, 0.105], radius: 0.045}
      l2: [{type: cylinder, from: [0.0, 0.0, 0.105], to: [0.0, 0.0, 0.16], radius: 0.04}]

  "232":
    name: joint_small_b
    kind: joint
    mass: 3.7
    links: [l0, l1, l2]
    joints:
      - {name: j1, type: revolute, parent: l0, child: l1, axis: [0.0, 1.0, 0.0], point: [0.0, 0.0, 0.065],
         limits: {lower: -2.0944, upper: 2.0944, velocity: 10.8353, effort: 22.3}}
      - {name: j2, type: revolute, parent: l1, child: l2, axis: [1.0, 0.0, 0.0], point: [0.0, 0.0, 0.135],
         limits: {lower: -2.0944, upper: 2.0944, velocity: 10.8353, effort: 22.3}}
    ports:
      - {name: proximal, link: l0, xyz: [0.0, 0.0, 0.0], rpy: [3.141592653589793, 0.0, 0.0]}
      - {name: distal, link: l2, xyz: [0.0, 0.0, 0.185], rpy: [0.0, 0.0, 0.0]}
    actuator: *small
    pid: *pid_small
    geometry:
      l0:
        - {type: cylinder, from: [0.0, 0.0, 0.0], to: [0.0, 0.0, 0.065], radius: 0.045}
        - {type: cylinder, from: [0.0, -0.055, 0.065], to: [0.0, 0.055, 0.065], radius: 0.045}
      l1:
        - {type: cylinder, from: [0.0, 0.0, 0.065], to: [0.0, 0.0, 0.135], radius: 0.04}
        - {type: cylinder, from: [-0.055, 0.0, 0.135], to: [0.055, 0.0, 0.135], radius: 0.045}
      l2: [{type: cylinder, from: [0.0, 0.0, 0.135], to: [0.0, 0.0, 0.185], radius: 0.04}]
