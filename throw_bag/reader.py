"""Opening a rosbag2 MCAP bag for reading, with one clear error for every bad input."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import yaml
from mcap.reader import make_reader
from mcap.stream_reader import StreamReader

MCAP_MAGIC = b'\x89MCAP0\r\n'


class BagError(Exception):
    """A bag that cannot be used; the text is the whole story, for one line on stderr."""


@dataclass
class Channel:
    id: int
    topic: str
    type: str
    metadata: dict
    # the schema record the channel refers to: the message definition the bag carries
    schema_encoding: str = ''
    schema: bytes = b''


def find_mcap(path: Path) -> Path:
    if not path.exists():
        raise BagError(f'{path}: no such bag (not a file or directory)')
    if path.is_dir():
        files = sorted(path.glob('*.mcap'))
        if not files:
            raise BagError(f'{path}: a directory without an .mcap file, so not a bag')
        return files[0]
    return path


def check_magic(mcap_path: Path) -> bool:
    """Refuse a file that does not start with the MCAP magic; True if it also ends with
    it (a finished file), which is checked before any record is read, so a large file
    that is not a finished MCAP is refused at once, not after a scan."""
    try:
        with open(mcap_path, 'rb') as f:
            head = f.read(len(MCAP_MAGIC))
            f.seek(0, 2)
            size = f.tell()
            f.seek(max(0, size - len(MCAP_MAGIC)))
            tail = f.read(len(MCAP_MAGIC))
    except OSError as exc:
        raise BagError(f'{mcap_path}: cannot read: {exc.strerror}') from None
    if head != MCAP_MAGIC:
        raise BagError(f'{mcap_path}: not an MCAP file (it does not start with the MCAP magic)')
    return size >= 2 * len(MCAP_MAGIC) and tail == MCAP_MAGIC


UNFINISHED = ('unfinished (no summary section): the recording did not end cleanly; '
              '`throw_replay recover {path}` saves what was written')


class Bag:
    """A finished bag: channels, counts and time range from its summary, and messages."""

    def __init__(self, path):
        self.path = Path(path)
        self.mcap_path = find_mcap(self.path)
        if not check_magic(self.mcap_path):
            raise BagError(f'{self.mcap_path}: ' + UNFINISHED.format(path=self.path))
        self.metadata = self._read_metadata_yaml()
        try:
            with open(self.mcap_path, 'rb') as f:
                reader = make_reader(f)
                self.header = reader.get_header()
                summary = reader.get_summary()
                self.custom = {}
                if summary is not None:
                    for record in reader.iter_metadata():
                        self.custom.update(record.metadata)
        except BagError:
            raise
        except Exception as exc:  # the mcap library raises many kinds on bad bytes
            raise BagError(f'{self.mcap_path}: truncated or corrupt ({describe(exc)}); if the '
                           f'recorder was killed, `throw_replay recover {self.path}` saves what '
                           'was written') from None
        if summary is None or summary.statistics is None:
            raise BagError(f'{self.mcap_path}: ' + UNFINISHED.format(path=self.path))
        self.statistics = summary.statistics
        self.channels = {}
        for cid, ch in summary.channels.items():
            schema = summary.schemas.get(ch.schema_id)
            self.channels[cid] = Channel(cid, ch.topic, schema.name if schema else '',
                                         dict(ch.metadata), schema.encoding if schema else '',
                                         bytes(schema.data) if schema else b'')
        if self.metadata:
            self.custom.update({str(k): str(v) for k, v in
                                (self.metadata.get('custom_data') or {}).items()})

    def _read_metadata_yaml(self) -> dict:
        """metadata.yaml's rosbag2_bagfile_information ({} for a bare .mcap), checked for
        the shape this tool reads: a mapping, whose custom_data is a mapping."""
        path = self.path / 'metadata.yaml'
        if not self.path.is_dir() or not path.exists():
            return {}
        where = f'{path}: not rosbag2 metadata'
        try:
            info = yaml.safe_load(path.read_bytes().decode('utf-8'))
        except UnicodeDecodeError as exc:
            raise BagError(f'{where} (not UTF-8 text: byte {exc.start})') from None
        except (OSError, yaml.YAMLError) as exc:
            raise BagError(f'{where} ({describe(exc)})') from None
        info = info.get('rosbag2_bagfile_information') if isinstance(info, dict) else None
        if not isinstance(info, dict):
            raise BagError(f'{where} (no rosbag2_bagfile_information mapping)')
        if not isinstance(info.get('custom_data') or {}, dict):
            raise BagError(f'{where} (custom_data is a {type(info["custom_data"]).__name__}, '
                           'not a mapping)')
        return info

    @property
    def start_ns(self) -> int:
        return self.statistics.message_start_time

    @property
    def duration_ns(self) -> int:
        return self.statistics.message_end_time - self.statistics.message_start_time

    def count(self, topic: str) -> int:
        return sum(self.statistics.channel_message_counts.get(c.id, 0)
                   for c in self.channels.values() if c.topic == topic)

    def topics(self) -> dict[str, str]:
        return {c.topic: c.type for c in self.channels.values()}

    def require(self, *topics) -> None:
        missing = [t for t in topics if self.count(t) == 0]
        if missing:
            raise BagError(f'{self.path}: no messages on {", ".join(missing)} (it has: '
                           f'{", ".join(sorted(self.topics())) or "no topics"})')

    def messages(self, topics=None):
        """(channel, log_time_ns, publish_time_ns, data) in log-time order."""
        wanted = None if topics is None else set(topics)
        try:
            with open(self.mcap_path, 'rb') as f:
                for _schema, channel, message in make_reader(f).iter_messages(
                        topics=None if wanted is None else sorted(wanted), log_time_order=True):
                    yield (self.channels[channel.id], message.log_time, message.publish_time,
                           message.data)
        except BagError:
            raise
        except Exception as exc:
            raise BagError(f'{self.mcap_path}: corrupt data ({describe(exc)})') from None

    def decoded(self, topic):
        """(log_time_ns, message) of one topic, as the installed ROS types: a message
        recorded under an older definition of its type has the fields that definition
        lacks empty (throw_bag/older.py)."""
        decode = None
        for channel, log_time, _pub, data in self.messages([topic]):
            if decode is None:
                decode = self.decoder(channel)
            try:
                yield log_time, decode(data)
            except Exception as exc:  # noqa: BLE001 - bytes that are not their type's
                raise BagError(f'{self.mcap_path}: a message on {topic} cannot be decoded as '
                               f'{channel.type} ({describe(exc)})') from None

    def decoder(self, channel: Channel):
        """data -> the installed class's message of a channel's bytes."""
        from rclpy.serialization import deserialize_message

        from msg_utils.schemas import UnknownType, message_class, message_definition

        cls = message_class(channel.type)
        try:
            current = message_definition(channel.type)
        except UnknownType:
            current = None
        recorded = channel.schema.decode('utf-8', 'replace')
        if channel.schema_encoding != 'ros2msg' or current is None or recorded == current:
            return lambda data: deserialize_message(data, cls)
        from throw_bag.older import decoder

        try:
            return decoder(channel.type, recorded, cls)
        except Exception as exc:  # noqa: BLE001 - a definition rosbags cannot parse
            raise BagError(f'{self.mcap_path}: the definition of {channel.type} it carries '
                           f'cannot be read ({describe(exc)})') from None


def describe(exc: Exception) -> str:
    text = str(exc).strip().splitlines()[0] if str(exc).strip() else ''
    return f'{type(exc).__name__}: {text}' if text else type(exc).__name__


def readable_prefix(mcap_path: Path):
    """Schemas, channels and messages of an unfinished MCAP, up to the last whole record.

    The mcap library's StreamReader reads records in order without the summary;
    at the cut-off point it raises, and everything before it is kept.
    """
    from mcap.records import Channel as ChannelRecord
    from mcap.records import Message, Schema

    schemas, channels, messages = {}, {}, []
    error = None
    try:
        with open(mcap_path, 'rb') as f:
            for record in StreamReader(f).records:
                if isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, ChannelRecord):
                    channels[record.id] = record
                elif isinstance(record, Message):
                    messages.append(record)
    except Exception as exc:  # the cut: a partial record at the end
        error = describe(exc)
    return schemas, channels, messages, error
