# Lecture 20, "Potential Fields for Rovers on 3D terrain" (Raja, Dutta, Venkatesh 2015):
# a GA tunes the weights of the potential field w1 F_att + w2 F_rep + w3 F_tan + w4 F_grad.
name: rover_hills
kind: rover
description: 6-wheel rover over seeded hills and rocks; GA-tuned potential field, IPOPT path, Exudyn drive
seed: 3
terrain:
  size: [32.0, 32.0]        # m
  resolution: 0.25          # m between heightmap samples (129 x 129)
  hills: {count: 7, size: [0.6, 2.0], radius: [3.0, 6.0]}   # m: heights, radii
  roughness: {amplitude: 0.03, wavelength: 0.8}             # m rms, m
rocks:
  random: {count: 14, radius: [0.3, 0.7]}                   # m; caps 0.6 x radius high
start: [3.0, 3.0]           # m
goal: [29.0, 28.0]          # m
rover:
  mass: 30.0                # kg, chassis; wheels 1 kg each
  wheel_radius: 0.15        # m
  track: 0.8                # m
  axles: [0.5, 0.0, -0.5]   # m, front, middle, rear
  speed: 1.0                # m/s cruise
  max_slope: 0.35           # rad
  clearance: 0.3            # m between the rover's reach and a rock
  motor: {resistance: 0.5, torque_constant: 0.03, gear_ratio: 0.016667}   # ohm, N m/A, g_m
weights:                    # w1..w4 (attractive, repulsive, tangential, gradient)
  lower: [0.0, 0.0, 0.0, 0.0]
  upper: [10.0, 10.0, 10.0, 10.0]
objectives: [f1, f2, f3, f4]   # NSGA-II over the lecture's four
ga: {population: 40, generations: 30, single_objective: true}   # + one GA per objective
refine: {solutions: 1, waypoint_spacing: 1.0, max_iter: 60}
sim: {step: 0.001, control_hz: 20.0}   # s explicit Euler step, Hz
