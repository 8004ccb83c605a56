# Lecture 20: four robots hold a rectangle and push it to a goal, switching active and passive.
name: push_to_goal
kind: push
description: 4 robots on a 0.6 x 0.4 m rectangle push it 2.3 m to a goal; a GA picks who pushes
seed: 5
arena: {width: 8.0, height: 8.0}
object:
  shape: {shape: rectangle, width: 0.6, height: 0.4}
  mass: 3.0
  ground_mu: 0.2
  start: [-1.0, -0.6, 0.0]
robots:
  min: 4               # placement GA with N fixed to 4 (robots.places would give them)
  max: 4
  radius: 0.1
  mass: 2.0
  wheel_radius: 0.05
  wheel_base: 0.16
  max_wheel_speed: 10.0
  max_wheel_torque: 0.5
goal:
  position: [1.0, 0.5]
  tolerance: 0.1
push:
  decision_s: 0.5       # s between active-set GAs
  population: 16
  generations: 8
  push_speed: 0.3       # m/s
  passive_gap: 0.04     # m
  min_gain: 0.5
  moment_tol: 0.3
sim:
  duration: 60.0
  control_hz: 20.0
  step: 0.002
ga:
  population: 60
  generations: 60
verify:
  solutions: 1
