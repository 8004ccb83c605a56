"""Fixtures of the tools tests: the sweep probe kind (tests/fixtures/sweep_probe)."""

from __future__ import annotations

import importlib
import os

import pytest

from tests.fixtures.sweep_probe import site


@pytest.fixture(scope="module")
def probe(tmp_path_factory):
    """The probe kind registered for the module's tests; its scenario's path."""
    for module in ("tools.runner", "tools.sweep_plot"):  # imported once, outside the tests
        importlib.import_module(module)
    added = site.enable(tmp_path_factory.mktemp("probe-site"))
    yield site.PROBE
    site.disable(added)


@pytest.fixture(scope="module")
def probe_env(tmp_path_factory):
    """The probe kind known here and to child processes (the environment to give them)."""
    target = tmp_path_factory.mktemp("probe-site")
    added = site.enable(target)
    yield dict(os.environ, PYTHONPATH=site.pythonpath(target))
    site.disable(added)
