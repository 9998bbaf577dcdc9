"""Localization: where an error comes from. ``trace`` measures each named intermediate
against its exact value and the error with it replaced; ``culprits`` attributes a
sweep's losses to the intermediates (the report renders them)."""
