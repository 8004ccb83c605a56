"""Synthetic frame streams shaped like a real run, for tests, benchmarks and demos.

No physics: a box outline, three fingertips circling it with contact-force arrows, a state
topic, and an optimiser converging on a two-objective front.
"""

from __future__ import annotations

import math
from collections.abc import Iterator

from sim.core import foxglove as fg
from sim.core.frames import Frame

GREY, BLUE, RED = fg.color(0.6, 0.6, 0.6), fg.color(0.2, 0.4, 1.0), fg.color(1.0, 0.2, 0.2)
STEP_NS = 5_000_000  # 200 Hz


def scene(i: int, step_ns: int = STEP_NS) -> Frame:
    t = i * step_ns
    a = 0.02 * i
    box = fg.entity(
        "object",
        t,
        lines=[fg.line([(0, 0), (0.1, 0), (0.1, 0.05), (0, 0.05)], rgba=GREY, kind=fg.LINE_LOOP)],
    )
    tips = [
        (0.05 + 0.07 * math.cos(a + 2.1 * k), 0.025 + 0.07 * math.sin(a + 2.1 * k))
        for k in range(3)
    ]
    fingers = fg.entity(
        "fingers",
        t,
        spheres=[fg.sphere(p, 0.005, rgba=BLUE) for p in tips],
        arrows=[fg.arrow(p, (0.3 * (0.05 - p[0]), 0.3 * (0.025 - p[1])), rgba=RED) for p in tips],
    )
    return Frame("/scene", "foxglove.SceneUpdate", t, fg.scene_update([box, fingers]))


def state(i: int, step_ns: int = STEP_NS, topic: str = "/grasp/state") -> Frame:
    t = i * step_ns
    return Frame(
        topic,
        "cosim.State",
        t,
        {
            "t": t / 1e9,
            "q": [0.02 * i, math.sin(0.02 * i), math.cos(0.02 * i)],
            "contact": {"n": 3, "active": i % 50 < 25},
            "phase": "squeeze",
        },
    )


def generation(g: int, objectives: tuple[str, ...] = ("force", "effort")) -> Frame:
    shift = 1.0 / (1 + g)
    front = [[x / 10, (1 - x / 10) ** 2 + shift] for x in range(11)]
    return Frame(
        "/optim/generation",
        "cosim.Generation",
        g,
        {
            "generation": g,
            "n_evals": 100 * (g + 1),
            "objectives": list(objectives),
            "front": front,
            "best": {objectives[0]: 0.0, objectives[1]: shift},
        },
    )


def run(n_steps: int = 400, n_generations: int = 20) -> Iterator[Frame]:
    """Generations first (optimise), then scene and state frames per step (simulate)."""
    for g in range(n_generations):
        yield generation(g)
    for i in range(n_steps):
        yield scene(i)
        yield state(i)
