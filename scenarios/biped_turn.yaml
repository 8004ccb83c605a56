name: biped_turn
kind: biped
description: The biped turning left by 0.15 rad (8.6 deg) every step on flat ground
seed: 2
gait:
  step_length: 0.14   # m
  step_time: 0.6      # s
  turn: 0.15          # rad per step, > 0 to the left
terrain: {type: flat, mu: 0.8}
ga: {population: 24, generations: 15}
refine: {solutions: 1, max_iter: 60}   # IPOPT iterations on the GA samples, then 10 dense
verify: {solutions: 1, steps: 4}
