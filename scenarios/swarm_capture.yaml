# Lecture 20: a swarm of differential-drive robots captures a moving object (form closure).
name: swarm_capture
kind: swarm_capture
description: GA picks N in [3, 8] and places; robots wait on the expanded boundary, then capture
seed: 2
arena: {width: 10.0, height: 10.0}     # m, centred at the origin
object:
  shape: {shape: rectangle, width: 0.6, height: 0.4}   # m
  mass: 3.0              # kg
  ground_mu: 0.2
  start: [-1.5, -0.5, 0.0]   # x, y (m), heading (rad)
  trajectory: {type: line, velocity: [0.08, 0.03]}     # m/s, until captured
robots:
  min: 3
  max: 8
  radius: 0.1            # m
  mass: 2.0              # kg
  wheel_radius: 0.05     # m
  wheel_base: 0.16       # m
  max_wheel_speed: 10.0  # rad/s (0.5 m/s top speed)
  max_wheel_torque: 0.5  # N m per wheel
  scatter_radius: [1.5, 3.0]   # m about the object's start
obstacles:
  - {radius: 0.25, center: [-1.0, 0.4], orbit: 0.7, speed: 0.25, phase: 0.0}   # crosses the robots' paths
placement:
  k: 2.0                 # N^k in the lecture's objective
  eps: 0.1
  boundary_points: 48
  margin: 0.3            # m, expanded boundary
capture:
  place_tol: 0.1
  approach_timeout: 25.0
  hold_s: 0.3
sim:
  duration: 40.0
  control_hz: 20.0
  step: 0.002
ga:
  population: 60
  generations: 60
refine:
  solutions: 1           # CasADi/IPOPT slides the GA's places along their edges
verify:
  solutions: 1           # simulated in Exudyn (the refined one when refinement ran)
