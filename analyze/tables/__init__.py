"""Episodes → Parquet: the episodes, steps and deliveries tables of an arm (:mod:`.export`) and the
compiled parser that turns ``/step`` JSON into columns (:mod:`.step_columns`)."""
