name: biped_slope
kind: biped
description: The biped walking up a 0.1 rad (5.7 deg) slope, feet flat on it, torso leaning forward
seed: 3
gait:
  step_length: 0.14   # m, horizontal
  step_time: 0.6      # s
  torso_lean: 0.05    # rad, forward
terrain: {type: slope, angle: 0.1, mu: 0.8}   # rad, > 0 uphill
ga: {population: 40, generations: 30}
refine: {solutions: 1, max_iter: 60}   # IPOPT iterations on the GA samples, then 10 dense
verify: {solutions: 1, steps: 4}
