"""The `grasp` kind: multifinger grasp synthesis on a 2D object (form and force closure)."""

from sim.core.registry import KindSpec

SPEC = KindSpec(
    name="grasp",
    config="sim.kinds.grasp.config:GraspConfig",
    kind="sim.kinds.grasp.kind:GraspKind",
    example="scenarios/grasp_form_rectangle.yaml",
    smoke=("ga.population=16", "ga.generations=4", "refine.solutions=1", "verify.solutions=1"),
)
