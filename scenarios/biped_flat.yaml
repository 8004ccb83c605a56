name: biped_flat
kind: biped
description: 14-DOF child-sized biped, one energy-optimal step on flat ground (GA then IPOPT), walked 4 steps in Exudyn
seed: 2
gait:
  step_length: 0.16   # m, stance ankle to the next foothold
  step_time: 0.6      # s per step (t_c - t_0)
terrain: {type: flat, mu: 0.8}
ga: {population: 24, generations: 15}
refine: {solutions: 1, max_iter: 60}   # IPOPT iterations on the GA samples, then 10 dense
verify: {solutions: 1, steps: 4}
