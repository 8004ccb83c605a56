"""The swarm kinds: differential-drive robots capture a moving object (`swarm_capture`), push a
captured object to a goal (`push`), or both (`capture_and_push`)."""

from sim.core.registry import KindSpec

_SMOKE = ("ga.population=12", "ga.generations=3", "verify.solutions=1")

CAPTURE = KindSpec(
    name="swarm_capture",
    config="sim.kinds.swarm.config:SwarmCaptureConfig",
    kind="sim.kinds.swarm.kind:SwarmCaptureKind",
    example="scenarios/swarm_capture.yaml",
    smoke=_SMOKE,
)
PUSH = KindSpec(
    name="push",
    config="sim.kinds.swarm.config:PushKindConfig",
    kind="sim.kinds.swarm.kind:PushKind",
    example="scenarios/push_to_goal.yaml",
    smoke=_SMOKE,
)
CAPTURE_AND_PUSH = KindSpec(
    name="capture_and_push",
    config="sim.kinds.swarm.config:CaptureAndPushConfig",
    kind="sim.kinds.swarm.kind:CaptureAndPushKind",
    example="scenarios/capture_and_push.yaml",
    smoke=_SMOKE,
)
