"""The builders: the controller, the station and the top diagram, wired from a scenario."""
