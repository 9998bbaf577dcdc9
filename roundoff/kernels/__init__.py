"""Floating-point building blocks with no I/O: Kahan's factorizations of triangle areas and
tetrahedron volumes, Cayley–Menger determinants, error-free transformations and robust
signs (a float filter with an exact fallback)."""
