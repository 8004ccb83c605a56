name: biped_ditch_moved
kind: biped_walk
description: biped_ditch with its ditch moved and turned, the crack further along it (a second shape for the walk's ditch check)
seed: 2
terrain:
  size: [3.0, 2.6]      # m
  resolution: 0.02      # m
  ditches:              # deep and wide, but a crack at y = 1.45..2.0 m (no ford)
    - points: [[1.25, 0.0], [1.3, 0.4], [1.35, 0.7], [1.45, 1.1], [1.55, 1.45], [1.62, 1.75], [1.7, 2.0], [1.75, 2.3], [1.8, 2.6]]
      width:  [0.5, 0.5, 0.5, 0.45, 0.02, 0.02, 0.02, 0.45, 0.5]      # m
      depth:  [0.4, 0.4, 0.4, 0.4, 0.4, 0.4, 0.4, 0.4, 0.4]          # m
      wall:   [0.04, 0.04, 0.04, 0.04, 0.02, 0.02, 0.02, 0.04, 0.04]  # m, banks
start: [0.5, 1.75]      # m
goal: [2.5, 1.5]        # m
footsteps: {step_length: 0.16, max_step: 0.28, max_turn: 0.2, long_turn: 0.1, goal_tol: 0.2, choose: path}
gait: {model: svr, step_time: 0.75}   # slower than the flat walks: the walked feet land where planned
refine: {solutions: 1, max_iter: 30}
verify: {solutions: 1}
