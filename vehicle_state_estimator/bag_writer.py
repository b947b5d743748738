"""Write ROS 2 messages to a single-file MCAP bag (zstd chunks) or a rosbag2 sqlite3 bag.

A single ``.mcap`` file with ``ros2msg`` schemas and ``cdr`` messages is what
``ros2 bag record -s mcap`` produces inside its directory; rosbags' ``Reader``, the
``mcap`` library, Foxglove and PlotJuggler all open it as it is. The output holds
no wall-clock time and no random ids, so the same messages give the same bytes.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from types import TracebackType
from typing import Any, Literal

from mcap.writer import CompressionType, Writer
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as Rosbag2Writer
from rosbags.typesys import Stores, get_typestore

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)

Storage = Literal["mcap", "sqlite3"]


class BagWriter:
    """Typed messages -> bag. Use as a context manager; topics are added on first write.

    ``storage='mcap'`` writes the single file ``path`` (``.mcap``); ``'sqlite3'``
    writes a rosbag2 directory ``path`` holding a ``.db3`` (rosbags' writer).
    """

    def __init__(
        self,
        path: str | Path,
        storage: Storage = "mcap",
        *,
        metadata: Mapping[str, Mapping[str, str]] | None = None,
        library: str = "vehicle_state_estimator",
        chunk_size: int = 4 * 1024 * 1024,
    ) -> None:
        """Open ``path`` for writing; it must not exist yet.

        Args:
            path: the .mcap file, or the rosbag2 directory for sqlite3.
            storage: "mcap" or "sqlite3".
            metadata: name -> key/value records stored with the bag (MCAP metadata
                records; rosbag2 ``custom_data`` for sqlite3, keys prefixed by name).
            library: the MCAP header's library field.
            chunk_size: uncompressed MCAP chunk size, bytes.

        Raises:
            FileExistsError: ``path`` exists.
            ValueError: unknown storage.
        """
        self.path = Path(path)
        if self.path.exists():
            raise FileExistsError(f"{self.path} exists already, not overwriting")
        self.storage = storage
        self._metadata = {name: dict(values) for name, values in (metadata or {}).items()}
        self._channels: dict[str, Any] = {}
        self._sequence: dict[str, int] = {}
        if storage == "mcap":
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._stream = open(self.path, "wb")  # noqa: SIM115 (closed in close())
            self._mcap = Writer(
                self._stream, chunk_size=chunk_size, compression=CompressionType.ZSTD
            )
            self._mcap.start(profile="ros2", library=library)
            self._schemas: dict[str, int] = {}
        elif storage == "sqlite3":
            self._rosbag = Rosbag2Writer(self.path, version=9, storage_plugin=StoragePlugin.SQLITE3)
            for name, values in self._metadata.items():
                for key, value in values.items():
                    self._rosbag.set_custom_data(f"{name}.{key}", value)
            self._rosbag.open()
        else:
            raise ValueError(f"storage must be 'mcap' or 'sqlite3', got {storage!r}")

    def add_topic(self, topic: str, msgtype: str) -> None:
        """Declare ``topic`` now (topics are otherwise declared on their first message)."""
        self._channel(topic, msgtype)

    def _channel(self, topic: str, msgtype: str) -> Any:
        channel = self._channels.get(topic)
        if channel is not None:
            return channel
        if self.storage == "mcap":
            schema = self._schemas.get(msgtype)
            if schema is None:
                text, _ = TYPESTORE.generate_msgdef(msgtype, ros_version=2)
                schema = self._mcap.register_schema(
                    name=msgtype, encoding="ros2msg", data=text.encode()
                )
                self._schemas[msgtype] = schema
            channel = self._mcap.register_channel(
                topic=topic, message_encoding="cdr", schema_id=schema
            )
        else:
            channel = self._rosbag.add_connection(topic, msgtype, typestore=TYPESTORE)
        self._channels[topic] = channel
        self._sequence[topic] = 0
        return channel

    def write(self, topic: str, log_time_ns: int, message: Any) -> None:
        """Serialise ``message`` (a rosbags dataclass) to CDR and write it at ``log_time_ns``."""
        msgtype = message.__msgtype__
        self.write_serialized(
            topic, msgtype, log_time_ns, TYPESTORE.serialize_cdr(message, msgtype)
        )

    def write_serialized(self, topic: str, msgtype: str, log_time_ns: int, data: bytes) -> None:
        """Write CDR bytes of type ``msgtype`` at ``log_time_ns`` (publish time = log time)."""
        channel = self._channel(topic, msgtype)
        if self.storage == "mcap":
            self._mcap.add_message(
                channel_id=channel,
                log_time=log_time_ns,
                data=data,
                publish_time=log_time_ns,
                sequence=self._sequence[topic],
            )
            self._sequence[topic] += 1
        else:
            self._rosbag.write(channel, log_time_ns, data)

    def close(self) -> None:
        """Finish the file (summary, index)."""
        if self.storage == "mcap":
            for name, values in self._metadata.items():
                self._mcap.add_metadata(name, values)
            self._mcap.finish()
            self._stream.close()
        else:
            self._rosbag.close()

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        self.close()
