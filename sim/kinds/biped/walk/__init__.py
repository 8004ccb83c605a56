"""The `biped_walk` kind: the biped of `sim.kinds.biped` (its model, gait, dynamics and
Exudyn walk) walking a wavefront footstep plan over uneven terrain and ditches."""
