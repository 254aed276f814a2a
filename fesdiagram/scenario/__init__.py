"""A scenario file -> a validated, resolved Scenario, and the typed plan of blocks."""
