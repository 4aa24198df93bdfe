"""Running a scenario: its simulation (`simulation.simulate`)."""
