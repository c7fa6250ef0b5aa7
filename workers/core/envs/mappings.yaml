# APGT's hand-coded state mappings between the six MuJoCo tasks (seed §5.4.1).
#
# APGT (Zhang et al. 2024) needs, for a target task and each source task, a map from target
# states to source states: the source critic reads the mapped states. The seed "hand coded
# mappings based on the physical similarity between variables (e.g. mapping the knee angle of
# the leg in Hopper to both knee angles in Walker2D)". This file writes that as data:
#
# * `tasks`: each task's observation variables, in the order the env returns them (Gymnasium
#   v5, positions of the root's x excluded, as the envs do by default), each with a physical
#   `role`. A source variable is fed the first target variable of the same role; a source
#   variable whose role the target lacks gets its `default` (raw units; 0 when not given: a
#   joint at rest, a velocity of zero).
# * `pairs`: explicit maps for a (target, source) pair, `source variable: target variable` (or
#   a number: a constant), that replace the role rule for the variables they name.
#
# * `actions`: each task's actuators, in the env's action order, each named by the state
#   variable of the joint it drives. SimKnoT's hand-written candidate maps
#   (`workers.core.correspondence.hand_written`) read them: a source actuator receives the mean
#   of the target actuators that drive the variable its own joint reads, and of those that
#   drive an unread variable of its joint's role (Hopper's thigh motor is fed, and drives,
#   both of Walker2d's thigh motors).
#
# The same task (same env id) is always mapped by the identity. Edit a copy and pass it with
# `--mappings FILE` (simknot transfer) or `apgt.mappings` (jobs); `python -m
# workers.core.envs.mappings FILE` checks a file against the installed envs and prints every map.
#
# Roles: height (of the torso), body_angle (torso / pole pitch), thigh, leg (knee), foot,
# forward_velocity, vertical_velocity, body_angular_velocity, thigh_velocity, leg_velocity,
# foot_velocity; the pendulums' cart: base_position; the double pendulum's second link:
# second_angle, second_angular_velocity, and the cosines that have no counterpart elsewhere.

tasks:
  InvertedPendulum-v5:
    - {name: cart_position, role: base_position}
    - {name: pole_angle, role: body_angle}
    - {name: cart_velocity, role: forward_velocity}
    - {name: pole_angular_velocity, role: body_angular_velocity}
  InvertedDoublePendulum-v5:
    - {name: cart_position, role: base_position}
    - {name: sin_pole_angle, role: body_angle}          # sin θ ≈ θ near upright
    - {name: sin_second_angle, role: second_angle}
    - {name: cos_pole_angle, role: cos_body_angle, default: 1.0}
    - {name: cos_second_angle, role: cos_second_angle, default: 1.0}
    - {name: cart_velocity, role: forward_velocity}
    - {name: pole_angular_velocity, role: body_angular_velocity}
    - {name: second_angular_velocity, role: second_angular_velocity}
    - {name: constraint_force, role: constraint_force}
  Hopper-v5:
    - {name: torso_height, role: height, default: 1.25}
    - {name: torso_angle, role: body_angle}
    - {name: thigh_angle, role: thigh}
    - {name: leg_angle, role: leg}
    - {name: foot_angle, role: foot}
    - {name: forward_velocity, role: forward_velocity}
    - {name: vertical_velocity, role: vertical_velocity}
    - {name: torso_angular_velocity, role: body_angular_velocity}
    - {name: thigh_angular_velocity, role: thigh_velocity}
    - {name: leg_angular_velocity, role: leg_velocity}
    - {name: foot_angular_velocity, role: foot_velocity}
  Walker2d-v5:
    - {name: torso_height, role: height, default: 1.25}
    - {name: torso_angle, role: body_angle}
    - {name: thigh_angle, role: thigh}
    - {name: leg_angle, role: leg}
    - {name: foot_angle, role: foot}
    - {name: thigh_left_angle, role: thigh}            # both legs read the one leg of Hopper
    - {name: leg_left_angle, role: leg}
    - {name: foot_left_angle, role: foot}
    - {name: forward_velocity, role: forward_velocity}
    - {name: vertical_velocity, role: vertical_velocity}
    - {name: torso_angular_velocity, role: body_angular_velocity}
    - {name: thigh_angular_velocity, role: thigh_velocity}
    - {name: leg_angular_velocity, role: leg_velocity}
    - {name: foot_angular_velocity, role: foot_velocity}
    - {name: thigh_left_angular_velocity, role: thigh_velocity}
    - {name: leg_left_angular_velocity, role: leg_velocity}
    - {name: foot_left_angular_velocity, role: foot_velocity}
  HalfCheetah-v5:
    - {name: torso_height, role: height}               # relative to the start: 0 at rest
    - {name: torso_angle, role: body_angle}
    - {name: back_thigh_angle, role: thigh}
    - {name: back_shin_angle, role: leg}
    - {name: back_foot_angle, role: foot}
    - {name: front_thigh_angle, role: thigh}
    - {name: front_shin_angle, role: leg}
    - {name: front_foot_angle, role: foot}
    - {name: forward_velocity, role: forward_velocity}
    - {name: vertical_velocity, role: vertical_velocity}
    - {name: torso_angular_velocity, role: body_angular_velocity}
    - {name: back_thigh_angular_velocity, role: thigh_velocity}
    - {name: back_shin_angular_velocity, role: leg_velocity}
    - {name: back_foot_angular_velocity, role: foot_velocity}
    - {name: front_thigh_angular_velocity, role: thigh_velocity}
    - {name: front_shin_angular_velocity, role: leg_velocity}
    - {name: front_foot_angular_velocity, role: foot_velocity}
  Swimmer-v5:
    - {name: tip_angle, role: body_angle}
    - {name: first_joint_angle, role: thigh}
    - {name: second_joint_angle, role: leg}
    - {name: forward_velocity, role: forward_velocity}
    - {name: sideways_velocity, role: vertical_velocity}
    - {name: tip_angular_velocity, role: body_angular_velocity}
    - {name: first_joint_angular_velocity, role: thigh_velocity}
    - {name: second_joint_angular_velocity, role: leg_velocity}

# * `bodies`: each task's kind of body. APGT reads a map between any two tasks the file
#   describes (its critics tolerate a rough one); SimKnoT offers the file's maps as candidate
#   maps a source policy acts through only between tasks of one kind: a pendulum's policy
#   fed a walker's torso angle, or a walker's fed a swimmer's joints, acts on nothing it knows
#   (Fig. 5.6's cells: such maps scored up to 0.95 in Eq. 5.12 with dynamics errors up to
#   46 times the fit's; docs/results.md).
bodies:
  InvertedPendulum-v5: cart-pole
  InvertedDoublePendulum-v5: cart-pole
  Hopper-v5: planar-legged
  Walker2d-v5: planar-legged
  HalfCheetah-v5: planar-legged
  Swimmer-v5: swimmer

actions:
  InvertedPendulum-v5: [cart_position]
  InvertedDoublePendulum-v5: [cart_position]
  Hopper-v5: [thigh_angle, leg_angle, foot_angle]
  Walker2d-v5: [thigh_angle, leg_angle, foot_angle, thigh_left_angle, leg_left_angle,
                foot_left_angle]
  HalfCheetah-v5: [back_thigh_angle, back_shin_angle, back_foot_angle, front_thigh_angle,
                   front_shin_angle, front_foot_angle]
  Swimmer-v5: [first_joint_angle, second_joint_angle]

pairs:
  # Hopper's one leg feeds both of Walker2d's legs by the role rule, and Walker2d's *right*
  # leg (the first of each role) feeds Hopper's. With Walker2d as the target and HalfCheetah
  # as the source, the cheetah's back leg reads Walker2d's right leg (the rule) and its front
  # leg the left one, so that its two legs move as two legs, not as one.
  Walker2d-v5:
    HalfCheetah-v5:
      front_thigh_angle: thigh_left_angle
      front_shin_angle: leg_left_angle
      front_foot_angle: foot_left_angle
      front_thigh_angular_velocity: thigh_left_angular_velocity
      front_shin_angular_velocity: leg_left_angular_velocity
      front_foot_angular_velocity: foot_left_angular_velocity
  HalfCheetah-v5:
    Walker2d-v5:  # the same two legs the other way round: the left leg reads the front one
      thigh_left_angle: front_thigh_angle
      leg_left_angle: front_shin_angle
      foot_left_angle: front_foot_angle
      thigh_left_angular_velocity: front_thigh_angular_velocity
      leg_left_angular_velocity: front_shin_angular_velocity
      foot_left_angular_velocity: front_foot_angular_velocity
