# Lecture 20: form closure of a star-shaped object with 4 frictionless point fingers.
name: grasp_form_star
kind: grasp
description: Form closure of a five-pointed star, 4 frictionless fingers, NSGA-II + IPOPT
seed: 7
object:
  shape: star
  points: 5
  r_outer: 0.1    # m
  r_inner: 0.045  # m
closure: form
boundary_points: 80
ga:
  population: 100
  generations: 200
refine:
  solutions: 4
verify:
  solutions: 4
  force: 1.0   # N
