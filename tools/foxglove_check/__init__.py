"""The official Foxglove client against `cosim run --foxglove`: per topic, the messages it
received against the run's MCAP (`python -m tools.foxglove_check`, see `__main__`)."""
