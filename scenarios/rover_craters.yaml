# Lecture 20, "Potential Fields for Rovers on 3D terrain": rocks among craters. The gradient
# force pulls down into a crater (a local minimum of the field) and the rocks push away,
# so the GA must balance the four weights to get through at all.
name: rover_craters
kind: rover
description: 6-wheel rover through a crater field strewn with rocks; GA-tuned potential field, IPOPT path, Exudyn drive
seed: 7
terrain:
  size: [32.0, 32.0]        # m
  resolution: 0.25          # m between heightmap samples
  craters: {count: 7, size: [0.3, 0.6], radius: [2.5, 5.0]}   # m: depths, radii
  features:
    - {type: crater, center: [15.0, 15.5], radius: 5.5, size: 0.7, rim: 0.3}   # m; rim x depth
  hills: {count: 2, size: [0.5, 1.2], radius: [4.0, 7.0]}
  roughness: {amplitude: 0.02, wavelength: 0.6}
rocks:
  fixed:                    # boulders across the straight line, one in the big crater, m
    - {center: [9.0, 9.6], radius: 0.8}
    - {center: [15.4, 15.3], radius: 0.9}
    - {center: [21.6, 21.0], radius: 0.7}
    - {center: [12.5, 17.5], radius: 0.6}
  random: {count: 20, radius: [0.3, 0.7]}
start: [3.0, 4.0]           # m
goal: [28.0, 27.0]          # m
rover: {speed: 1.0, max_slope: 0.4, clearance: 0.3}   # m/s, rad, m
weights: {lower: [0.0, 0.0, 0.0, 0.0], upper: [10.0, 10.0, 10.0, 10.0]}
ga: {population: 40, generations: 30, single_objective: true}   # + one GA per objective
refine: {solutions: 1}
sim: {step: 0.001, control_hz: 20.0}
