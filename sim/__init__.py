"""Scenario kinds: configs, vectorised problems and Exudyn models. Imports none of optim/bridge/tools."""
