"""Symbolic code generation for piezoancf: `python -m piezoancf.codegen [--check]`.

Imports SymPy, CasADi and jinja2 lazily (the runtime never imports this package).
"""
