name: biped_ditch
kind: biped_walk
description: The biped crosses an irregular ditch where it is narrow (a crack it steps over) or shallow (gentle banks), on a wavefront path
seed: 1
terrain:
  size: [3.0, 2.6]      # m
  resolution: 0.02      # m
  ditches:              # deep and wide, but a crack at y = 0.8 m and a shallow ford at y = 2.0 m
    - points: [[1.5, 0.0], [1.35, 0.3], [1.42, 0.55], [1.5, 1.05], [1.6, 1.35], [1.5, 1.7], [1.45, 1.9], [1.45, 2.1], [1.5, 2.3], [1.55, 2.6]]
      width:  [0.5, 0.5, 0.02, 0.02, 0.45, 0.5, 0.3, 0.3, 0.5, 0.5]        # m
      depth:  [0.4, 0.4, 0.4, 0.4, 0.4, 0.4, 0.03, 0.03, 0.4, 0.4]         # m
      wall:   [0.04, 0.04, 0.02, 0.02, 0.04, 0.04, 0.4, 0.4, 0.04, 0.04]   # m, banks
start: [0.5, 0.9]       # m
goal: [2.5, 1.2]        # m
footsteps: {step_length: 0.16, max_step: 0.28, max_turn: 0.2, long_turn: 0.1, goal_tol: 0.2, choose: path}
gait: {model: svr, step_time: 0.75}   # slower than the flat walks: the walked feet land where planned
refine: {solutions: 1, max_iter: 30}
verify: {solutions: 1}
