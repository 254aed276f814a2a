"""Studies over many runs: the protocol, sweeps, the walker's validation."""
