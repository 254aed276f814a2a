"""Lab procedures: recordings, sessions, calibrations, identification, the simulated lab."""
