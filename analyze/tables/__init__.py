"""Episodes → Parquet: the episodes, steps and deliveries tables of an arm — their columns
(:mod:`.schemas`), the conversion of a slice of episodes into rows (:mod:`.conversion`, whose
``/step`` JSON is parsed into columns by :mod:`record.episode.compiled.step_columns`), the plan,
manifests and parallel conversion of a study's arms (:mod:`.export`), and copies of the tables on
an object store (:mod:`.object_store`)."""
