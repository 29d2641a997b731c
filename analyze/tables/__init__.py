"""Episodes → Parquet: the episodes, steps and deliveries tables of an arm (:mod:`.export`); the
``/step`` JSON is parsed into columns by :mod:`record.episode.compiled.step_columns`."""
