"""Reading cosim MCAP files back: frames, metadata, attachments, and what a killed run left."""

from __future__ import annotations

import io
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO

from mcap.reader import SeekingReader
from mcap.records import Attachment, Channel, Footer, Message, MessageIndex, Metadata, Schema
from mcap.stream_reader import StreamReader

from bridge import codec
from bridge.mcap_sink import METADATA_NAME
from sim.core.frames import Frame, timeline_of

_MAGIC = b"\x89MCAP0\r\n"


class NotMcapError(ValueError):
    """The file does not start with MCAP's magic bytes: something else than a recording."""


def check_mcap(f: IO[bytes], path: str | Path) -> None:
    """Raise NotMcapError unless the file starts like an MCAP file. An empty file, or one cut
    inside the magic, is a recording killed before anything reached the disk: not an error."""
    head = f.read(len(_MAGIC))
    f.seek(0)
    if not _MAGIC.startswith(head):
        raise NotMcapError(f"{path} is not an MCAP file (it does not start with MCAP's magic)")


@dataclass(frozen=True)
class TopicSummary:
    topic: str
    schema: str
    message_count: int
    timeline: str
    start_ns: int | None
    end_ns: int | None


@dataclass(frozen=True)
class McapSummary:
    """What `cosim inspect` prints. For a truncated file the counts are what was recovered."""

    path: Path
    complete: bool
    topics: list[TopicSummary]
    time_range: dict[str, tuple[int, int]]  # timeline -> (first, last) log_time_ns
    metadata: dict[str, str]  # the `cosim` metadata record
    attachments: list[str]
    message_count: int
    recovered_messages: int  # equals message_count for a complete file
    error: str | None = None  # why reading a truncated file stopped
    all_metadata: dict[str, dict[str, str]] = field(default_factory=dict)

    def render(self) -> str:
        """Plain text for a terminal (no square brackets: safe to print through rich)."""
        if self.complete:
            head = f"{self.path}: complete, {self.message_count} messages"
        else:
            head = (
                f"{self.path}: TRUNCATED (the writer did not finish), recovered "
                f"{self.recovered_messages} messages; reading stopped at: {self.error}"
            )
        rows = [("topic", "schema", "messages", "timeline", "first .. last")]
        for t in self.topics:
            span = "-" if t.start_ns is None else f"{_fmt(t.timeline, t.start_ns)} .. "
            span += "" if t.end_ns is None else _fmt(t.timeline, t.end_ns)
            rows.append((t.topic, t.schema, str(t.message_count), t.timeline, span))
        widths = [max(len(r[i]) for r in rows) for i in range(4)]
        lines = [head, ""]
        lines += [
            "  ".join(c.ljust(w) for c, w in zip(r, widths, strict=False)) + "  " + r[4]
            for r in rows
        ]
        for name, record in self.all_metadata.items():
            pairs = ", ".join(f"{k}={v}" for k, v in record.items())
            lines.append(f"metadata {name}: {pairs}")
        lines.append("attachments: " + (", ".join(self.attachments) or "none"))
        return "\n".join(lines)


def _fmt(timeline: str, value: int) -> str:
    return str(value) if timeline == "generation" else f"{value / 1e9:.3f} s"


def is_complete(path: str | Path) -> bool:
    """True when the file ends with a footer and magic, i.e. `finish()` ran."""
    with open(path, "rb") as f:
        return _is_complete(f)


def _is_complete(f: IO[bytes]) -> bool:
    try:
        size = f.seek(0, io.SEEK_END)
        if size < 2 * len(_MAGIC) + 29:
            return False
        f.seek(size - len(_MAGIC))
        if f.read(len(_MAGIC)) != _MAGIC:
            return False
        f.seek(0)
        SeekingReader(f).get_summary()
        return True
    except Exception:  # anything unreadable is "not complete"
        return False
    finally:
        f.seek(0)


class _Scan:
    """One linear pass over whatever records a (possibly truncated) file holds.

    This is what `NonSeekingReader.iter_messages(log_time_order=False)` does underneath, plus
    metadata and attachments in the same pass; the error that ends a truncated file is kept.
    """

    def __init__(self, f: IO[bytes]) -> None:
        self._f = f
        self.schemas: dict[int, Schema] = {}
        self.channels: dict[int, Channel] = {}
        self.metadata: dict[str, dict[str, str]] = {}
        self.attachments: dict[str, bytes] = {}
        self.footer_seen = False
        self.error: str | None = None

    def messages(self) -> Iterator[tuple[Channel, Message]]:
        try:
            for record in StreamReader(self._f).records:
                if isinstance(record, Message):
                    yield self.channels[record.channel_id], record
                elif isinstance(record, Schema):
                    self.schemas[record.id] = record
                elif isinstance(record, Channel):
                    self.channels[record.id] = record
                elif isinstance(record, Metadata):
                    self.metadata[record.name] = dict(record.metadata)
                elif isinstance(record, Attachment):
                    self.attachments[record.name] = bytes(record.data)
                elif isinstance(record, Footer):
                    self.footer_seen = True
        except Exception as exc:  # a truncated file ends in some error
            self.error = f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__

    def schema_name(self, channel: Channel) -> str:
        schema = self.schemas.get(channel.schema_id)
        return schema.name if schema is not None else ""


def _frame(topic: str, schema: str, message: Message) -> Frame:
    return Frame(topic, schema, message.log_time, codec.decode(message.data))


def read_frames(path: str | Path, *, allow_truncated: bool = False) -> Iterator[Frame]:
    """Frames in file order (the order they were written).

    A complete file is read with the seeking reader through its index. A truncated one raises
    ValueError unless `allow_truncated`, then yields what the linear scan recovers. A file
    that is not an MCAP raises NotMcapError.
    """
    with open(path, "rb") as f:
        check_mcap(f, path)
        if _is_complete(f):
            reader = SeekingReader(f)
            for schema, channel, message in reader.iter_messages(log_time_order=False):
                yield _frame(channel.topic, schema.name if schema else "", message)
            return
        if not allow_truncated:
            raise ValueError(
                f"{path} is not a complete MCAP file (writer killed before finish()?); "
                "pass allow_truncated=True to read what it holds"
            )
        scan = _Scan(f)
        for channel, message in scan.messages():
            yield _frame(channel.topic, scan.schema_name(channel), message)


def _counts_and_ranges(
    f: IO[bytes], reader: SeekingReader
) -> tuple[dict[int, int], dict[int, tuple[int, int]]]:
    """Message counts and log-time ranges per channel, from the message indexes alone."""
    summary = reader.get_summary()
    assert summary is not None
    counts: dict[int, int] = {}
    ranges: dict[int, tuple[int, int]] = {}
    for chunk_index in summary.chunk_indexes:
        for channel_id, offset in chunk_index.message_index_offsets.items():
            f.seek(offset)
            record = next(StreamReader(f, skip_magic=True, emit_chunks=True).records)
            assert isinstance(record, MessageIndex)
            times = [t for t, _ in record.records]
            if not times:
                continue
            counts[channel_id] = counts.get(channel_id, 0) + len(times)
            lo, hi = min(times), max(times)
            if channel_id in ranges:
                lo, hi = min(lo, ranges[channel_id][0]), max(hi, ranges[channel_id][1])
            ranges[channel_id] = (lo, hi)
    return counts, ranges


def _summarise(
    path: Path,
    complete: bool,
    channels: dict[int, tuple[str, str]],
    counts: dict[int, int],
    ranges: dict[int, tuple[int, int]],
    metadata: dict[str, dict[str, str]],
    attachments: list[str],
    error: str | None,
) -> McapSummary:
    topics = []
    time_range: dict[str, tuple[int, int]] = {}
    for channel_id, (topic, schema) in sorted(channels.items(), key=lambda kv: kv[1][0]):
        rng = ranges.get(channel_id)
        timeline = timeline_of(topic)
        topics.append(
            TopicSummary(
                topic=topic,
                schema=schema,
                message_count=counts.get(channel_id, 0),
                timeline=timeline,
                start_ns=rng[0] if rng else None,
                end_ns=rng[1] if rng else None,
            )
        )
        if rng:
            old = time_range.get(timeline, rng)
            time_range[timeline] = (min(old[0], rng[0]), max(old[1], rng[1]))
    total = sum(counts.values())
    return McapSummary(
        path=path,
        complete=complete,
        topics=topics,
        time_range=time_range,
        metadata=metadata.get(METADATA_NAME, {}),
        attachments=attachments,
        message_count=total,
        recovered_messages=total,
        error=error,
        all_metadata=metadata,
    )


def inspect(path: str | Path) -> McapSummary:
    """Topics, counts, time ranges, metadata and attachments; recovers what it can if truncated."""
    path = Path(path)
    with open(path, "rb") as f:
        check_mcap(f, path)
        if _is_complete(f):
            reader = SeekingReader(f)
            summary = reader.get_summary()
            assert summary is not None
            counts, ranges = _counts_and_ranges(f, reader)
            channels = {
                cid: (ch.topic, summary.schemas[ch.schema_id].name if ch.schema_id else "")
                for cid, ch in summary.channels.items()
            }
            metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
            names = [a.name for a in summary.attachment_indexes]
            return _summarise(path, True, channels, counts, ranges, metadata, names, None)
        scan = _Scan(f)
        counts = {}
        ranges = {}
        for channel, message in scan.messages():
            cid, t = channel.id, message.log_time
            counts[cid] = counts.get(cid, 0) + 1
            lo, hi = ranges.get(cid, (t, t))
            ranges[cid] = (min(lo, t), max(hi, t))
        channels = {cid: (ch.topic, scan.schema_name(ch)) for cid, ch in scan.channels.items()}
        error = scan.error or ("no footer" if not scan.footer_seen else None)
        names = list(scan.attachments)
        return _summarise(path, False, channels, counts, ranges, scan.metadata, names, error)


def read_metadata(path: str | Path, name: str = METADATA_NAME) -> dict[str, str]:
    """The metadata record `name` (scenario name, seed, version for `cosim`); KeyError if absent."""
    with open(path, "rb") as f:
        check_mcap(f, path)
        if _is_complete(f):
            records = {m.name: dict(m.metadata) for m in SeekingReader(f).iter_metadata()}
        else:
            scan = _Scan(f)
            for _ in scan.messages():
                pass
            records = scan.metadata
    if name not in records:
        raise KeyError(f"{path} has no metadata record {name!r} (has {sorted(records)})")
    return records[name]


def read_attachments(path: str | Path) -> dict[str, bytes]:
    """Every attachment by name (the last one of a name), truncated files too."""
    with open(path, "rb") as f:
        check_mcap(f, path)
        if _is_complete(f):
            return {a.name: bytes(a.data) for a in SeekingReader(f).iter_attachments()}
        scan = _Scan(f)
        for _ in scan.messages():
            pass
        return scan.attachments


def read_attachment(path: str | Path, name: str) -> bytes:
    """The bytes of attachment `name` (e.g. `scenario.yaml`); KeyError if absent."""
    found = read_attachments(path)
    if name not in found:
        raise KeyError(f"{path} has no attachment {name!r} (has {sorted(found)})")
    return found[name]
