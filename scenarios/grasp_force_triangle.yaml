# Lecture 20: force closure with 3 point fingers with friction; the fingers span a triangle.
name: grasp_force_triangle
kind: grasp
description: Force closure of an irregular pentagon, 3 fingers with friction (mu 0.4)
seed: 3
object:
  shape: polygon
  vertices:   # m, counter-clockwise
    - [-0.09, -0.05]
    - [0.08, -0.06]
    - [0.11, 0.03]
    - [0.01, 0.08]
    - [-0.08, 0.05]
closure: force
mu: 0.4
boundary_points: 72
ga:
  population: 100
  generations: 150
refine:
  solutions: 4
verify:
  solutions: 4
  force: 1.0   # N
