"""The mutation-testing configuration points at files that exist (it names paths, so a moved
module or test file must be renamed there too), and the script refuses unknown modules."""

from __future__ import annotations

import tomllib
from pathlib import Path

from tools import mutation

ROOT = Path(__file__).resolve().parents[2]
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())


def test_every_mutated_module_and_its_tests_exist() -> None:
    table = PYPROJECT["tool"]["cosim"]["mutation"]
    assert set(table) == set(PYPROJECT["tool"]["mutmut"]["only_mutate"])
    for module, tests in table.items():
        assert (ROOT / module).is_file(), module
        assert tests, module
        for test in tests:
            path, _, name = test.partition("::")
            assert (ROOT / path).is_file(), test
            if name:  # a test function, or one case of it (`name[param]`)
                assert f"def {name.partition('[')[0]}(" in (ROOT / path).read_text(), test


def test_copied_folders_exist() -> None:
    for name in (*mutation.COPIED, *PYPROJECT["tool"]["mutmut"]["source_paths"]):
        assert (ROOT / name).is_dir(), name


def test_unknown_modules_are_refused(capsys) -> None:
    assert mutation.main(["sim/no_such_module.py"]) == 2
    assert "error: not a mutation-tested module: sim/no_such_module.py" in capsys.readouterr().err


def test_list_names_every_module(capsys) -> None:
    assert mutation.main(["--list"]) == 0
    listed = [line.split(":")[0] for line in capsys.readouterr().out.splitlines()]
    assert listed == list(PYPROJECT["tool"]["cosim"]["mutation"])


def test_scratch_config_narrows_mutmut_to_one_module(tmp_path, monkeypatch) -> None:
    monkeypatch.setattr(mutation, "SCRATCH", tmp_path)
    base = {k: v for k, v in PYPROJECT["tool"]["mutmut"].items() if k != "only_mutate"}
    where = mutation.prepare("optim/ga.py", ["tests/optim/test_ga.py"], base)
    config = tomllib.loads((where / "pyproject.toml").read_text())["tool"]["mutmut"]
    assert config["only_mutate"] == ["optim/ga.py"]
    assert config["pytest_add_cli_args_test_selection"] == ["tests/optim/test_ga.py"]
    assert config["process_isolation"] == "forkserver"
    # a pytest section of its own, without xdist's workers (mutmut runs tests in one process)
    pytest_options = tomllib.loads((where / "pyproject.toml").read_text())["tool"]["pytest"]
    addopts = pytest_options["ini_options"]["addopts"].split()
    assert "-n" not in addopts and "--dist" not in addopts and "--strict-markers" in addopts
    assert (
        pytest_options["ini_options"]["markers"]
        == PYPROJECT["tool"]["pytest"]["ini_options"]["markers"]
    )
    assert (where / "optim" / "ga.py").read_text() == (ROOT / "optim" / "ga.py").read_text()
    assert (where / "tests" / "optim" / "test_ga.py").is_file()
