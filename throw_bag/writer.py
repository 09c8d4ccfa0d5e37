"""Writing rosbag2 (Jazzy) bags in MCAP.

A bag is a directory `<name>/` with `metadata.yaml` (version 9) and `<name>_0.mcap`:
profile `ros2`, one `ros2msg` schema per type (with its dependencies), one `cdr`
channel per topic whose metadata holds the offered QoS profiles and the type hash,
chunked, with message indexes and a summary (docs/bags.md has the conventions).
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import yaml
from mcap.writer import CompressionType, Writer

from msg_utils import qos
from msg_utils.schemas import message_definition, type_hash

ROS_DISTRO = 'jazzy'
DEFAULT_CHUNK_SIZE = 768 * 1024  # rosbag2's default
COMPRESSION = {'none': CompressionType.NONE, 'zstd': CompressionType.ZSTD,
               'lz4': CompressionType.LZ4}


@dataclass
class TopicRecord:
    name: str
    type: str
    channel_id: int
    qos_profiles: list
    type_hash: str
    count: int = 0


@dataclass
class BagWriter:
    """Writes one bag directory; close() finalises the MCAP and writes metadata.yaml.

    flush() ends the chunk in progress and pushes it to the file, so a process killed
    without warning leaves every message up to the last flush readable.
    """

    directory: Path
    chunk_size: int = DEFAULT_CHUNK_SIZE
    compression: str = 'none'
    custom_data: dict = field(default_factory=dict)

    def __post_init__(self):
        self.directory = Path(self.directory)
        if self.directory.exists():
            raise FileExistsError(f'bag {self.directory} already exists')
        self.directory.mkdir(parents=True)
        self.mcap_path = self.directory / f'{self.directory.name}_0.mcap'
        self._file = open(self.mcap_path, 'wb')
        self._writer = Writer(self._file, chunk_size=self.chunk_size,
                              compression=COMPRESSION[self.compression])
        self._writer.start(profile='ros2', library='ball_throw throw_record')
        if self.custom_data:
            self._writer.add_metadata('ball_throw', {k: str(v) for k, v in self.custom_data.items()})
        self._schemas: dict[str, int] = {}
        self.topics: dict[str, TopicRecord] = {}
        self.first_ns = None
        self.last_ns = None
        self.closed = False

    def add_topic(self, name: str, type_name: str, qos_profiles: list[dict],
                  hash_string: str | None = None) -> TopicRecord:
        if name in self.topics:
            return self.topics[name]
        if type_name not in self._schemas:
            self._schemas[type_name] = self._writer.register_schema(
                name=type_name, encoding='ros2msg',
                data=message_definition(type_name).encode())
        hash_string = type_hash(type_name) if hash_string is None else hash_string
        channel = self._writer.register_channel(
            topic=name, message_encoding='cdr', schema_id=self._schemas[type_name],
            metadata={'offered_qos_profiles': qos.to_yaml(qos_profiles),
                      'topic_type_hash': hash_string})
        record = TopicRecord(name, type_name, channel, qos_profiles, hash_string)
        self.topics[name] = record
        return record

    def write(self, topic: TopicRecord, data: bytes, log_time_ns: int, publish_time_ns: int):
        self._writer.add_message(channel_id=topic.channel_id, log_time=log_time_ns, data=data,
                                 publish_time=publish_time_ns, sequence=topic.count)
        topic.count += 1
        if self.first_ns is None or log_time_ns < self.first_ns:
            self.first_ns = log_time_ns
        if self.last_ns is None or log_time_ns > self.last_ns:
            self.last_ns = log_time_ns

    @property
    def message_count(self) -> int:
        return sum(t.count for t in self.topics.values())

    def flush(self) -> None:
        if not self.closed:
            self._writer.flush()

    def close(self) -> Path:
        if self.closed:
            return self.directory
        self._writer.finish()
        self._file.close()
        self.closed = True
        (self.directory / 'metadata.yaml').write_text(yaml.safe_dump(
            self.metadata(), sort_keys=False, default_flow_style=False))
        return self.directory

    def metadata(self) -> dict:
        start = self.first_ns if self.first_ns is not None else time.time_ns()
        duration = (self.last_ns - self.first_ns) if self.first_ns is not None else 0
        name = self.mcap_path.name
        return {'rosbag2_bagfile_information': {
            'version': 9,
            'storage_identifier': 'mcap',
            'duration': {'nanoseconds': duration},
            'starting_time': {'nanoseconds_since_epoch': start},
            'message_count': self.message_count,
            'topics_with_message_count': [
                {'topic_metadata': {'name': t.name, 'type': t.type, 'serialization_format': 'cdr',
                                    'offered_qos_profiles': t.qos_profiles,
                                    'type_description_hash': t.type_hash},
                 'message_count': t.count}
                for t in self.topics.values()],
            'compression_format': '',
            'compression_mode': '',
            'relative_file_paths': [name],
            'files': [{'path': name, 'starting_time': {'nanoseconds_since_epoch': start},
                       'duration': {'nanoseconds': duration},
                       'message_count': self.message_count}],
            'custom_data': {k: str(v) for k, v in self.custom_data.items()},
            'ros_distro': ROS_DISTRO,
        }}
