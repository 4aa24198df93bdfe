"""Running a scenario: the results record (`SimulationResult`) and the print simulation; the
simulation itself is `c4drake.simulation`."""
