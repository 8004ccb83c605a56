"""The run's verdict from hand-made solution lists: every simulated solution must pass, the
failed ones are named by their result.json index, and nothing simulated is not a pass."""

from __future__ import annotations

from sim.core.verdict import NOT_CHECKED, verdict_lines, verdict_of


def _sol(verification):
    return {"objectives": {"f": 1.0}, "stage": "ga", "verification": verification}


def test_every_simulated_solution_passed() -> None:
    sols = [_sol(None), _sol({"passed": True}), _sol({"passed": True, "reason": "unused"})]
    v = verdict_of(sols)
    assert v == {"passed": True, "checked": 2, "failed": [], "why": []}
    assert verdict_lines(v) == ["verdict: passed (physics confirmed 2 of 2 simulated solutions)"]


def test_one_failure_fails_the_run_and_is_named_by_its_index() -> None:
    sols = [
        _sol({"passed": True}),
        _sol(None),
        _sol({"passed": False, "reason": "the biped fell at 4.80 s"}),
        _sol({"passed": False}),
    ]
    v = verdict_of(sols)
    assert v["passed"] is False
    assert (v["checked"], v["failed"]) == (3, [2, 3])
    assert v["why"] == ["#2: the biped fell at 4.80 s", "#3: failed its physics check"]
    assert verdict_lines(v) == [
        "verdict: FAILED (2 of 3 simulated solutions)",
        "  #2: the biped fell at 4.80 s",
        "  #3: failed its physics check",
    ]


def test_nothing_simulated_is_not_a_pass() -> None:
    for sols in ([], [_sol(None)], [_sol({"max_displacement": 0.1})]):
        v = verdict_of(sols)
        assert v["passed"] is None and v["checked"] == 0 and v["why"] == [NOT_CHECKED]
        assert verdict_lines(v)[0].startswith("verdict: not checked")


def test_long_reasons_are_wrapped_and_indented_under_their_index() -> None:
    v = verdict_of([_sol({"passed": False, "reason": "word " * 40})])
    head, *rest = verdict_lines(v, width=40)
    assert head == "verdict: FAILED (1 of 1 simulated solutions)"
    assert rest[0].startswith("  #0: word") and len(rest) > 2
    assert all(len(line) <= 40 and line.startswith("    ") for line in rest[1:])
