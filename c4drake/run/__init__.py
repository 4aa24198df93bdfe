"""Running a scenario: its simulation (`simulation.simulate`), the results record
(`SimulationResult`) and the print simulation."""
