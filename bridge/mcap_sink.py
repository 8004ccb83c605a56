"""MCAP recording of frames: the crash-safe record of a run."""

from __future__ import annotations

import time
from pathlib import Path
from typing import IO

from mcap.well_known import MessageEncoding, SchemaEncoding
from mcap.writer import LIBRARY_IDENTIFIER, CompressionType, Writer

from bridge import codec, schemas
from bridge.sink import ClosesOnExit
from sim.core.frames import Frame

METADATA_NAME = "cosim"
_MEDIA_TYPES = {
    ".yaml": "application/yaml",
    ".yml": "application/yaml",
    ".json": "application/json",
}


def media_type_of(name: str) -> str:
    """Media type for an attachment, from its file name."""
    return _MEDIA_TYPES.get(Path(name).suffix.lower(), "application/octet-stream")


class McapSink(ClosesOnExit):
    """Writes frames as JSON messages to a chunked, indexed, ZSTD-compressed MCAP file.

    Crash safety: the mcap Writer only writes a chunk when it exceeds `chunk_size` (default
    1 MB, which a killed run loses whole), so chunks are small and the writer is flushed (chunk
    closed and the file object flushed to the OS) at least every `flush_interval_s` of wall
    time, checked on each write. A SIGKILL then loses at most that interval of frames; the
    non-seeking reader recovers the rest (see `bridge.mcap_read.inspect`).
    """

    def __init__(
        self,
        path: str | Path,
        *,
        metadata: dict[str, str],
        attachments: dict[str, bytes] | None = None,
        chunk_size: int = 64 * 1024,
        flush_interval_s: float = 0.5,
    ) -> None:
        self.path = Path(path)
        self._file: IO[bytes] = open(self.path, "wb")  # noqa: SIM115 - closed in close()
        self._writer = Writer(self._file, chunk_size=chunk_size, compression=CompressionType.ZSTD)
        self._writer.start(profile="", library=f"cosim-bridge; {LIBRARY_IDENTIFIER}")
        self._writer.add_metadata(METADATA_NAME, {str(k): str(v) for k, v in metadata.items()})
        for name, data in (attachments or {}).items():
            self._writer.add_attachment(
                create_time=0, log_time=0, name=name, media_type=media_type_of(name), data=data
            )
        self._file.flush()
        self._schema_ids: dict[str, int] = {}
        self._channels: dict[str, tuple[int, str]] = {}  # topic -> (channel id, schema name)
        self._sequence: dict[int, int] = {}
        self._flush_interval_s = flush_interval_s
        self._last_flush = time.monotonic()
        self._closed = False
        self.messages_written = 0

    def _channel(self, frame: Frame) -> int:
        found = self._channels.get(frame.topic)
        if found is not None:
            channel_id, schema_name = found
            if schema_name != frame.schema:
                raise ValueError(
                    f"topic {frame.topic} carries {schema_name}, got a frame of {frame.schema}"
                )
            return channel_id
        schema_id = self._schema_ids.get(frame.schema)
        if schema_id is None:
            schema_id = self._writer.register_schema(
                frame.schema, SchemaEncoding.JSONSchema, schemas.schema_bytes(frame.schema)
            )
            self._schema_ids[frame.schema] = schema_id
        channel_id = self._writer.register_channel(frame.topic, MessageEncoding.JSON, schema_id)
        self._channels[frame.topic] = (channel_id, frame.schema)
        return channel_id

    def write(self, frame: Frame) -> None:
        """Append one frame: log_time = publish_time = log_time_ns; sequence 0, 1, … per topic."""
        if self._closed:
            raise ValueError(f"McapSink {self.path} is closed")
        data = codec.encode(frame)  # raises before anything is registered or written
        channel_id = self._channel(frame)
        sequence = self._sequence.get(channel_id, 0)
        self._sequence[channel_id] = sequence + 1
        self._writer.add_message(
            channel_id=channel_id,
            log_time=frame.log_time_ns,
            publish_time=frame.log_time_ns,
            data=data,
            sequence=sequence,
        )
        self.messages_written += 1
        now = time.monotonic()
        if now - self._last_flush >= self._flush_interval_s:
            self.flush()
            self._last_flush = now

    def attach(self, name: str, data: bytes) -> None:
        """Add an attachment after the start (e.g. a scenario that arrived over Zenoh)."""
        if self._closed:
            raise ValueError(f"McapSink {self.path} is closed")
        self._writer.add_attachment(
            create_time=0, log_time=0, name=name, media_type=media_type_of(name), data=data
        )

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        """Add a metadata record; readers take the last record of a name."""
        if self._closed:
            raise ValueError(f"McapSink {self.path} is closed")
        self._writer.add_metadata(name, {str(k): str(v) for k, v in data.items()})

    def flush(self) -> None:
        """Close the open chunk and hand everything to the OS (survives SIGKILL, not power loss)."""
        self._writer.flush()

    def close(self) -> None:
        """Write the summary and index (`finish()`) and close the file; idempotent."""
        if self._closed:
            return
        self._closed = True
        try:
            self._writer.finish()
        finally:
            self._file.close()
