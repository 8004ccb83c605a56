# Lecture 20: form closure of a rectangle with 4 frictionless point fingers.
name: grasp_form_rectangle
kind: grasp
description: Form closure of a 0.2 x 0.1 m rectangle, 4 frictionless fingers, NSGA-II + IPOPT
seed: 1
object:
  shape: rectangle
  width: 0.2   # m
  height: 0.1  # m
closure: form
boundary_points: 64
ga:
  population: 100
  generations: 200
refine:
  solutions: 4
verify:
  solutions: 4
  force: 1.0   # N
