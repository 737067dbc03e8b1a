"""Sparse linear algebra: scaling, factorization (banded Cholesky, PARDISO, SuperLU), solves."""
