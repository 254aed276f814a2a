"""The runners: simulate, replay and real time on one run core."""
