name: biped_rough
kind: biped_walk
description: The biped walks over gentle seeded undulations and a low hill to a goal, on a wavefront path
seed: 3
terrain:
  size: [2.6, 1.6]      # m
  resolution: 0.02      # m
  bumps:
    - {center: [1.3, 0.5], radius: 0.35, height: 0.12}   # a hill the wave goes round
  roughness: {amplitude: 0.006, wavelength: 0.6}         # m rms, m
start: [0.4, 0.8]
goal: [2.2, 0.8]
footsteps: {step_length: 0.16, max_turn: 0.2, goal_tol: 0.2, choose: path}
gait: {model: svr, step_time: 0.75}   # slower than the flat walks: the walked feet land where planned
refine: {solutions: 1, max_iter: 30}
verify: {solutions: 1}
