"""Sampling: case families, their file format, the generators and their geometry.

``model`` (Family, CaseBatch), ``files`` (the TOML format), ``registry`` (generators by
name), ``geometry`` (shared placement), ``generators/`` (one module per kind),
``strategies`` (hypothesis strategies over the same shapes).
"""

from roundoff.cases import generators
from roundoff.cases.files import (
    FamilyError,
    default_cases_dir,
    load_families,
    load_family,
    parse_family,
)
from roundoff.cases.model import (
    BLOCK,
    MAX_INSTANCES,
    MAX_SWEEP_VALUES,
    ROLES,
    USER_FAMILY,
    CaseBatch,
    Family,
    Sweep,
    user_batch,
)
from roundoff.cases.registry import GeneratorSpec, generator, generator_names, known_generators

__all__ = [
    "BLOCK",
    "MAX_INSTANCES",
    "MAX_SWEEP_VALUES",
    "ROLES",
    "USER_FAMILY",
    "CaseBatch",
    "Family",
    "FamilyError",
    "GeneratorSpec",
    "Sweep",
    "default_cases_dir",
    "generator",
    "generator_names",
    "generators",
    "known_generators",
    "load_families",
    "load_family",
    "parse_family",
    "user_batch",
]
