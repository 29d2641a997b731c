"""Episodes → Parquet: the episodes, steps and deliveries tables of an arm — their columns
(:mod:`.schemas`), the conversion of a slice of episodes into rows (:mod:`.conversion`, whose
``/step`` JSON is parsed into columns by :mod:`record.episode.compiled.step_columns`), the plan,
manifests and parallel conversion of a study's arms (:mod:`.export`), copies of the tables on an
object store (:mod:`.object_store`), and where an analysis reads them from (:mod:`.source`: the
local cache or the store, behind one protocol)."""
