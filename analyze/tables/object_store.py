"""A study's Parquet tables on an S3-compatible object store: written there, analysed from there.

``s3://bucket/prefix`` holds ``<prefix>/<study>/tables/<table>/arm=<arm>/part-<k>.parquet`` — the
same hive layout as ``OUT/<study>/tables`` — so any Parquet reader (pyarrow, polars, DuckDB with
its ``httpfs`` extension, Spark) reads it directly. Groundhog itself goes through pyarrow's S3
file system, which is part of the pyarrow wheel (no further dependency).

Credentials and the endpoint come from the usual AWS variables — ``AWS_ACCESS_KEY_ID``,
``AWS_SECRET_ACCESS_KEY``, ``AWS_SESSION_TOKEN``, ``AWS_REGION`` (or ``AWS_DEFAULT_REGION``) and,
for MinIO, Ceph or any other S3-compatible store, ``AWS_ENDPOINT_URL`` (``http://host:9000``) —
or from the arguments of :class:`ObjectStore`. Tables read back are received data: each part must
have the episodes table's columns and types, and only the parts of the study's own arms are read
(a name found in the store never chooses what is read).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from urllib.parse import urlparse

import pyarrow as pa
import pyarrow.parquet as pq

from policies.errors import one_line
from record.episode import StudyLayout
from record.episode.layout import TABLES

from ..errors import AnalyzeError
from .schemas import EPISODES_SCHEMA

__all__ = ["ObjectStore"]


@dataclass(frozen=True)
class ObjectStore:
    """``s3://bucket/prefix`` and how to reach it (None: from the environment)."""

    url: str
    endpoint: str | None = None
    region: str | None = None
    access_key: str | None = None
    secret_key: str | None = None

    def __post_init__(self) -> None:
        parsed = urlparse(self.url)
        if parsed.scheme != "s3" or not parsed.netloc:
            raise AnalyzeError(f"an object store is given as s3://bucket/prefix, got {self.url!r}")
        prefix = parsed.path.strip("/")
        if prefix and any(part in ("", ".", "..") for part in prefix.split("/")):
            raise AnalyzeError(f"{self.url!r}: empty, '.' or '..' parts in the prefix")

    @property
    def _root(self) -> str:
        parsed = urlparse(self.url)
        return f"{parsed.netloc}/{parsed.path.strip('/')}".rstrip("/")

    def filesystem(self) -> Any:  # pyarrow.fs.S3FileSystem (pyarrow ships no type stubs)
        from pyarrow import fs

        endpoint = self.endpoint or os.environ.get("AWS_ENDPOINT_URL_S3") or os.environ.get("AWS_ENDPOINT_URL")
        region = self.region or os.environ.get("AWS_REGION") or os.environ.get("AWS_DEFAULT_REGION")
        options: dict[str, object] = {"region": region or "us-east-1"}
        if endpoint:
            parsed = urlparse(endpoint if "://" in endpoint else f"https://{endpoint}")
            options.update(endpoint_override=parsed.netloc, scheme=parsed.scheme)
        if self.access_key or self.secret_key:
            options.update(access_key=self.access_key, secret_key=self.secret_key)
        return fs.S3FileSystem(**options)

    def check_reachable(self) -> None:
        """Fail now, in one line, if the bucket cannot be reached or does not exist (before an
        analysis whose tables would then have nowhere to go).

        Raises:
            AnalyzeError: the bucket is missing, or the endpoint refused or could not be reached.
        """
        from pyarrow import fs

        bucket = urlparse(self.url).netloc
        try:
            info = self.filesystem().get_file_info(bucket)
        except OSError as exc:
            raise AnalyzeError(f"cannot reach s3://{bucket}: {one_line(str(exc))[:300]}") from None
        if info.type == fs.FileType.NotFound:
            raise AnalyzeError(f"s3://{bucket}: no such bucket at the endpoint (create it first)")

    def part(self, study: str, table: str, arm: str, part: int = 0) -> str:
        """Where part ``part`` of ``table`` of ``arm`` lives in the store (bucket/key)."""
        layout = StudyLayout.of(Path("/"), study)  # names checked as for a local output
        local = layout.table_part(table, arm, part)
        return f"{self._root}/{local.relative_to(layout.root.parent).as_posix()}"

    def upload(self, layout: StudyLayout, arms: Sequence[str]) -> int:
        """Copy the tables of ``arms`` (episodes, steps, deliveries; every part) into the store;
        return the bytes written."""
        filesystem = self.filesystem()
        written = 0
        for arm in arms:
            for table in TABLES:
                for local in sorted(layout.table_dir(table, arm).glob("part-*.parquet")):
                    part = int(local.stem.removeprefix("part-"))
                    data = local.read_bytes()
                    try:
                        with filesystem.open_output_stream(self.part(layout.root.name, table, arm, part)) as out:
                            out.write(data)
                    except OSError as exc:
                        raise AnalyzeError(f"{self.url}: cannot write {table} of arm {arm}: {exc}") from None
                    written += len(data)
        return written

    def episodes(self, study: str, arm: str) -> pa.Table | None:
        """The episodes table of ``arm`` read from the store (None when the store has none).

        Raises:
            AnalyzeError: the part is not an episodes table of this format.
        """
        key = self.part(study, "episodes", arm)
        filesystem = self.filesystem()
        try:
            with filesystem.open_input_file(key) as f:
                table = pq.read_table(f)
        except FileNotFoundError:
            return None
        except (OSError, pa.ArrowInvalid) as exc:
            if "NoSuchKey" in str(exc) or "does not exist" in str(exc):
                return None
            raise AnalyzeError(f"s3://{key}: not a Parquet table: {exc}") from None
        expected = {f.name: f.type for f in EPISODES_SCHEMA}
        got = {f.name: f.type for f in table.schema}
        wrong = [n for n, t in expected.items() if got.get(n) != t]
        if wrong:
            raise AnalyzeError(
                f"s3://{key}: column {wrong[0]} is missing or not {expected[wrong[0]]}: not an "
                "episodes table of this format"
            )
        return table.select(list(expected))
