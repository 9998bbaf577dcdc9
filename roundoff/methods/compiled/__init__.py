"""The evaluations compiled with numba: one loop per case, each the scalar form of its
numpy reference in :mod:`roundoff.methods` (the same operations in the same order, so
the two agree bit for bit; ``tests/test_compiled.py`` checks it on every family and both
dtypes). Imported on first use, never by ``import roundoff``.
"""
