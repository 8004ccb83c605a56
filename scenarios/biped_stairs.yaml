name: biped_stairs
kind: biped
description: The biped climbing stairs of 4 cm, one stair per step (treads one step long)
seed: 2
gait:
  step_length: 0.25   # m, = tread depth
  step_time: 0.7      # s
  clearance: 0.02     # m, least lift of the swing sole over the stair edges
terrain: {type: stairs, height: 0.04, mu: 0.8}   # m per stair, > 0 up
ga: {population: 24, generations: 15}
refine: {solutions: 1, max_iter: 60}   # IPOPT iterations on the GA samples, then 10 dense
verify: {solutions: 1, steps: 4}
