"""Groundhog's own episodes, written and read by compiled code where doing it one message object
at a time would cost more than the trial: the swarm world's message encoder (:mod:`.swarm_json`),
the ``/step`` parser (:mod:`.step_columns`) and the walk of a file's decompressed chunks that finds
the messages it parses (:mod:`.chunk_walk`). Each produces or accepts exactly what its pure-Python
counterpart does — msgspec's own encoder and strict decoder, the scanner's Python walk — and is
tested against it."""
