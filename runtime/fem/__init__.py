"""The discretisation: mesh, quadrature, kernel loader, unknown numbering, constraints,
loads and assembly of residual and Jacobian."""
