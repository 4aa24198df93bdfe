"""Studies over many poses or runs: the wrench-feasible workspace, single-cable loss."""
