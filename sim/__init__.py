"""Scenario kinds: configs, vectorised problems, Exudyn models. Imports no other package."""
