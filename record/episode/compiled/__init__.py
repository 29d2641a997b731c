"""Groundhog's own JSON, written and read by compiled code where decoding or encoding one message
object at a time would cost more than the trial: the swarm world's message encoder
(:mod:`.swarm_json`) and the ``/step`` parser (:mod:`.step_columns`). Each produces or accepts
exactly the bytes the message types of :mod:`record.episode.schema` encode, and is tested against
msgspec's own encoder and strict decoder."""
