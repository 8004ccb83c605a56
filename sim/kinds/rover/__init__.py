"""The `rover` kind (issue 9): a 6-wheel rover on 3D terrain, after lecture 20's "Potential
Fields for Rovers on 3D terrain" (Raja, Dutta and Venkatesh 2015).

Modules, one job each: `config` (the YAML schema), `terrain` (heightmap, derived maps, mesh),
`field` (the potential field and its rollout for a whole population), `quasistatic` (the
6-wheel force balance), `objectives` (f1..f4 and the constraint measurements of paths),
`problem` (the GA's Problem), `refine` (the CasADi path NLP), `exudyn_model` (the Exudyn
rover), `follower` (the built-in controller), `drive` (one Exudyn run: records, summary),
`table` (the lecture's table), `figures` (terrain.png), `kind` (the runner's adapter).
Only `config` is imported when a scenario is validated.
"""

from sim.core.registry import KindSpec

SPEC = KindSpec(
    name="rover",
    config="sim.kinds.rover.config:RoverConfig",
    kind="sim.kinds.rover.kind:RoverKind",
    example="scenarios/rover_hills.yaml",
    smoke=("ga.population=8", "ga.generations=2", "refine.max_iter=5", "verify.max_time=4"),
)
