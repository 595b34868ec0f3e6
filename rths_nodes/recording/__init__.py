"""MCAP recording of a run (DESIGN §7): writing, message definitions, reading."""
