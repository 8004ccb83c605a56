"""Biped tests: the kind is registered here for `parse_scenario` until the lead's kind adapter
registers it in `sim.registry`."""

from __future__ import annotations

import pytest

from sim import registry


@pytest.fixture(autouse=True)
def _biped_registered(monkeypatch: pytest.MonkeyPatch) -> None:
    if "biped" not in registry.KINDS:
        monkeypatch.setitem(
            registry.KINDS, "biped", ("sim.kinds.biped.config:BipedConfig", "sim.kinds.biped:-")
        )
