"""Frame sinks (MCAP, Rerun, Zenoh). Knows the Frame type, nothing of robots."""
