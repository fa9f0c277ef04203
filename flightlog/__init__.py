"""Flight logs: MCAP recording, reading and recovery."""
