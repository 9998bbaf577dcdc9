"""The contract every stage shares: dtypes and precisions, statuses, input validation,
what an evaluation returns and the finished :class:`Solution`."""
