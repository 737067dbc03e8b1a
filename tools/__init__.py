"""Studies, the paper's tables and figures, and benchmarks: tools built on the library.

The library never imports this package; the command line loads it only for ``study``,
``paper`` and ``bench``.
"""
