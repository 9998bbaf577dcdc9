"""The registered generators, one module per kind; importing this registers them all."""

# ruff: noqa: I001 — the import order is the registration order (the order `roundoff cases` lists).
from roundoff.cases.generators import basic
from roundoff.cases.generators import paper
from roundoff.cases.generators import applications
from roundoff.cases.generators import edges

__all__ = ["applications", "basic", "edges", "paper"]
