"""The `biped` kind: a 14-DOF biped's energy-optimal step under the ZMP constraint (lecture 20),
optimised by a GA then IPOPT, and walked in Exudyn.

Modules: `config` (schema), `model` (the one description of the tree), `spatial` (vector
algebra over numpy or CasADi), `dynamics` (kinematics, leg IK, recursive Newton-Euler),
`gait` (the 9 parameters to joint trajectories and torques), `zmp` (support polygons),
`problem` (the GA Problem), `refine` (its CasADi NLP),
`exudyn_model` (the walk), `figures` (gait.png). GA + IPOPT as one call, a function of
(config, optional warm start P), is `tools.biped_optimise.optimise_step` (sim imports no
optim).
"""

from sim.core.registry import KindSpec

SPEC = KindSpec(
    name="biped",
    config="sim.kinds.biped.config:BipedConfig",
    kind="sim.kinds.biped.kind:BipedKind",
    example="scenarios/biped_flat.yaml",
    smoke=("ga.population=12", "ga.generations=3", "refine.max_iter=8", "verify.steps=1"),
)

#: biped_walk's smoke run: the planner is asked to come within 1.65 m of the goal, so its
#: examples walk 2-4 steps (biped_rough 2, biped_ditch 3, biped_ditch_moved 4; at 1.5 m they
#: walked one more each): the first step and the steered later ones, the learned gait and
#: each step's NLP all still run
_WALK_SMOKE = ("refine.max_iter=3", "footsteps.max_steps=6", "footsteps.goal_tol=1.65")

#: the biped walking from a start to a goal over a heightmap: wavefront footstep planning,
#: learned and refined gaits per step, the whole walk in Exudyn: the sub-package `walk`
#: (config, terrain, footsteps, problem, kind, figures), which imports the biped's model
WALK = KindSpec(
    name="biped_walk",
    config="sim.kinds.biped.walk.config:BipedWalkConfig",
    kind="sim.kinds.biped.walk.kind:WalkKind",
    example="scenarios/biped_rough.yaml",
    smoke=_WALK_SMOKE,
)
