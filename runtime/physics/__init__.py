"""Which physical effects a scene calls for (the registry comes from the generated catalog)."""
