"""What every scenario has: `ScenarioBase` with the sections the runner reads, the shared
field types, and what a scenario costs (for the server's caps).

Kinds extend `ScenarioBase` with their own fields and may narrow the shared sections (other
defaults, a richer `verify`). Models are strict: unknown keys are errors, values frozen.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

#: every model: unknown keys are errors, values frozen, floats finite (no .inf or .nan)
Strict = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)
Length = Annotated[float, Field(gt=0, le=100, description="m")]

#: every GA run is capped at this many evaluations by the schema (the server caps lower)
MAX_EVALUATIONS = 5_000_000


class FieldValueError(ValueError):
    """A cross-field check failing on one named field: `FieldValueError("ga.population", msg)`.

    Raised in model validators so that the error points at the field, not the whole file.
    """

    def __init__(self, field: str, message: str):
        super().__init__(f"{FIELD_TAG}{field}{FIELD_TAG}{message}")


FIELD_TAG = "\x1f"


class GAConfig(BaseModel):
    """The optimisation budget (pymoo NSGA-II for several objectives, GA for one)."""

    model_config = Strict
    population: int = Field(default=100, ge=4, le=5000)
    generations: int = Field(default=200, ge=1, le=5000)
    optimiser: Literal["ga", "exact", "auto"] = Field(
        default="ga",
        description="ga: the GA (NSGA-II); exact: enumerate every k-of-n bit string (kinds "
        "whose decision is one, e.g. grasp fingers); auto: exact when C(n, k) <= exact_limit",
    )
    exact_limit: int = Field(
        default=3_000_000,
        ge=1,
        le=50_000_000,
        description="largest number of subsets the exact enumeration may evaluate; with the "
        "GA, its front is measured against the exact one when that many suffice",
    )
    front_quality: bool = Field(
        default=True,
        description="when the GA runs on a k-of-n problem whose exact set fits exact_limit, "
        "also enumerate it and report the GA front's share of its hypervolume",
    )
    single_objective: bool = Field(
        default=False,
        description="also optimise each objective alone (one GA each, same budget): the "
        "lecture's table beside the front; results as solutions of stage 'single'",
    )
    seed: int | None = Field(
        default=None,
        ge=0,
        le=2**32 - 1,
        description="the GA's own seed (default: the scenario's): search one terrain, object "
        "or world, made from the scenario seed, with several GA seeds",
    )

    @model_validator(mode="after")
    def _budget(self) -> GAConfig:
        if self.population * self.generations > MAX_EVALUATIONS:
            raise FieldValueError(
                "generations", "population x generations exceeds the budget cap of 5,000,000"
            )
        return self


class RefineConfig(BaseModel):
    """How many GA solutions IPOPT refines (where the kind has a CasADi formulation)."""

    model_config = Strict
    solutions: int = Field(default=4, ge=0, le=50, description="GA solutions refined by IPOPT")
    max_iter: int = Field(default=200, ge=1, le=5000)


class VerifyBase(BaseModel):
    """How many chosen solutions the runner simulates in Exudyn; kinds add their settings."""

    model_config = Strict
    solutions: int = Field(default=4, ge=0, le=50, description="chosen solutions simulated")


@dataclass(frozen=True)
class CostItem:
    """One figure of what a run costs, with the fields it comes from (for error messages)."""

    name: str  # the server's cap of the same name limits it
    value: float
    source: str  # e.g. "ga.population x ga.generations"


class ScenarioBase(BaseModel):
    """Fields every scenario has; kinds extend it. Unknown keys are errors.

    The runner reads `ga` (the GA budget), `refine` (how many GA solutions IPOPT refines) and
    `verify.solutions` (how many chosen solutions are simulated); nothing else of a kind's
    config leaves the kind except through `cost()` and `lockstep()`.
    """

    model_config = Strict

    name: str = Field(pattern=r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$", description="run-folder name")
    kind: str
    description: str = Field(default="", max_length=500)
    seed: int = Field(default=0, ge=0, le=2**32 - 1, description="the one seed of every draw")
    ga: GAConfig = GAConfig()
    refine: RefineConfig = RefineConfig()
    verify: VerifyBase = VerifyBase()

    def cost(self) -> list[CostItem]:
        """What one run costs, compared with the server's caps before it is admitted. Kinds
        with long simulations add their integration and control steps."""
        return [
            CostItem(
                "evaluations",
                self.ga.population * self.ga.generations,
                "ga.population x ga.generations",
            ),
            CostItem("refinements", self.refine.solutions, "refine.solutions"),
            CostItem("simulations", self.verify.solutions, "verify.solutions"),
        ]

    def lockstep(self) -> Any:
        """The lock-step co-simulation this scenario asks for (a `sim.core.kind.LockStepSpec`),
        or None: runs without an external controller."""
        return None


class ControllerConfig(BaseModel):
    """Who drives the simulated robots: the kind's built-in controller, or an external agent
    over Zenoh in lock step (`cosim run --zenoh`, see bridge/zenoh_cosim.py)."""

    model_config = Strict
    kind: Literal["builtin", "zenoh"] = "builtin"
    agent: str = Field(
        default="agent", pattern=r"^[A-Za-z0-9_-]{1,64}$", description="agent name in the keys"
    )
    timeout_s: float = Field(default=1.0, gt=0, le=3600, description="s per control step")
    on_timeout: Literal["hold", "abort"] = Field(
        default="abort", description="hold: reuse the agent's last action; abort: fail the run"
    )
    wait_s: float = Field(default=30.0, ge=0, le=3600, description="s to wait for the agent")
