"""`--set a.b.c=v` merges into the objects on its path, also into objects the file does not
write (they start from the kind's default, not the bare section's), and an error in an
object an override made names the option typed, not `file:1:1`."""

from __future__ import annotations

import pytest

from sim.core.scenario import ScenarioError, parse_scenario

BIPED = "name: b\nkind: biped\n"  # every section left to the kind's defaults
PUSH = """name: p
kind: push
object: {shape: {shape: rectangle, width: 0.6, height: 0.4}}
goal: {position: [1.5, 0.0]}
sim: {duration: 12.0, step: 0.004}
"""


def test_a_set_inside_a_section_the_file_omits_keeps_the_kinds_defaults_for_it():
    # the biped's ga section defaults to 40 x 30 (the bare GAConfig's are 100 x 200)
    plain = parse_scenario(BIPED, "b.yaml")
    assert (plain.ga.population, plain.ga.generations) == (40, 30)
    config = parse_scenario(BIPED, "b.yaml", ["ga.seed=3"])
    assert (config.ga.population, config.ga.generations, config.ga.seed) == (40, 30, 3)
    assert config.refine.max_iter == 60  # untouched sections as they were


def test_a_set_three_levels_deep_merges_at_every_level():
    # robot.pelvis defaults to a Link of 4 kg (the Link model has no default mass)
    config = parse_scenario(BIPED, "b.yaml", ["robot.pelvis.inertia=[0.1, 0.1, 0.1]"])
    assert config.robot.pelvis.mass == 4.0
    assert config.robot.pelvis.inertia == (0.1, 0.1, 0.1)
    assert config.robot.torso.mass == 10.0 and config.robot.thigh_length == 0.30


def test_a_set_merges_into_an_object_the_file_writes():
    config = parse_scenario(PUSH, "p.yaml", ["sim.control_hz=10"])
    assert (config.sim.duration, config.sim.step, config.sim.control_hz) == (12.0, 0.004, 10.0)


def test_a_mapping_value_replaces_the_object():
    config = parse_scenario(PUSH, "p.yaml", ["sim={duration: 5.0}"])
    assert (config.sim.duration, config.sim.step) == (5.0, 0.002)  # SimConfig's own step


def test_an_error_in_an_object_an_override_made_names_the_option():
    text = PUSH.replace("object: {shape: {shape: rectangle, width: 0.6, height: 0.4}}\n", "")
    with pytest.raises(ScenarioError) as err:
        parse_scenario(text, "p.yaml", ["object.mass=2.0"])
    assert [str(i) for i in err.value.issues] == [
        "--set object.mass=2.0: object.shape: Field required"
    ]


def test_an_error_in_a_cross_field_check_of_a_made_object_names_the_option():
    # the pelvis inertia violates the triangle inequality: a check of the whole Link
    with pytest.raises(ScenarioError) as err:
        parse_scenario(BIPED, "b.yaml", ["robot.pelvis.inertia=[0.1, 0.1, 0.5]"])
    (issue,) = err.value.issues
    assert str(issue).startswith("--set robot.pelvis.inertia=[0.1, 0.1, 0.5]: robot.pelvis")


def test_an_error_in_the_value_typed_names_the_option():
    with pytest.raises(ScenarioError) as err:
        parse_scenario(PUSH, "p.yaml", ["sim.step=5"])
    assert [str(i) for i in err.value.issues] == [
        "--set sim.step=5: sim.step: Input should be less than or equal to 0.05"
    ]
