"""The swarm kinds: differential-drive robots capture a moving object (`swarm_capture`), push a
captured object to a goal (`push`), or both (`capture_and_push`)."""

from sim.core.registry import KindSpec

_SMOKE = ("ga.population=12", "ga.generations=3", "verify.solutions=1")
#: capture_and_push's smoke run ends partway through the push (its example's object is
#: captured at 8 s): every stage, the push's decisions and the log still run, the walk to the
#: goal does not. push_to_goal's logs nothing before it reaches the goal, so it goes all the way
_CAPTURE_AND_PUSH_SMOKE = (*_SMOKE, "sim.duration=11")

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
    smoke=_CAPTURE_AND_PUSH_SMOKE,
)
