"""The MCAP container underneath the episode format: a lean writer (:mod:`.mcap_file`) and a strict
linear scanner (:mod:`.mcap_scan`), both building and walking the records with ``struct`` where the
``mcap`` library's per-message objects would cost more than the episode itself."""

from .mcap_file import CHUNK_SIZE, McapFile
from .mcap_scan import MAGIC, ScanResult, scan

__all__ = ["CHUNK_SIZE", "MAGIC", "McapFile", "ScanResult", "scan"]
