"""Solvers on an assembled problem: Newton, statics, generalized-α dynamics, run-time checks,
checkpoints."""
