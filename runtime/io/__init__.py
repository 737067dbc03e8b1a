"""Run folders, result files, plots, and the run driver behind ``piezoancf run``."""
