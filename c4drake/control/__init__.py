"""Control laws and the registry of the controllers a scenario can name."""
