"""What to simulate: the scene schema and its parser, materials, and the Python model builder."""
