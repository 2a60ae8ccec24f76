"""Everything that solves: the Solution type, solvers, plots and the CLI."""
