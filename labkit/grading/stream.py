"""The results stream: one JSON object per line, written by the pytest plugin, read by the runner.

Events (``"event"`` key):

- ``collected`` — ``nodeid, topic, name, description, points, visibility, time_limit``;
- ``start`` — ``nodeid``: the test is about to run (setup, call, teardown);
- ``result`` — ``nodeid, outcome ("passed" | "failed"), feedback, duration``.

Each line is written with one ``write`` on a file opened for appending and
flushed at once, so a reader never sees half a line from a live writer and a
process that dies loses at most the line it was writing.
"""

from __future__ import annotations

import json
import os
import threading
from pathlib import Path
from typing import Any

__all__ = ["EventFile", "EventPipe", "EventWriter", "event_channel", "parse_events", "read_events"]


class EventWriter:
    """Appends events to a stream file, or to an inherited pipe given as ``fd:N``."""

    def __init__(self, path: str | os.PathLike):
        text = str(path)
        if text.startswith("fd:"):
            self.path = None
            self._fd = int(text[3:])
        else:
            self.path = Path(path)
            self._fd = os.open(self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)

    def write(self, event: str, **fields: Any) -> None:
        line = json.dumps({"event": event, **fields}, ensure_ascii=True) + "\n"
        os.write(self._fd, line.encode())

    def close(self) -> None:
        if self._fd >= 0:
            os.close(self._fd)
            self._fd = -1


def read_events(path: str | os.PathLike, offset: int = 0) -> tuple[list[dict[str, Any]], int]:
    """The complete events after byte ``offset`` and the offset to continue from.

    A trailing partial line (a writer killed mid-write) is left for later;
    lines that are not JSON objects are skipped.
    """
    try:
        with open(path, "rb") as stream:
            stream.seek(offset)
            data = stream.read()
    except FileNotFoundError:
        return [], offset
    end = data.rfind(b"\n") + 1
    return parse_events(data[:end]), offset + end


def parse_events(data: bytes) -> list[dict[str, Any]]:
    """The events in complete lines ``data``; lines that are not JSON objects are skipped."""
    events = []
    for raw in data.splitlines():
        try:
            event = json.loads(raw)
        except (json.JSONDecodeError, UnicodeDecodeError):
            continue
        if isinstance(event, dict) and isinstance(event.get("event"), str):
            events.append(event)
    return events


class EventPipe:
    """A pipe for the event stream: the writer inherits ``write_fd`` (``fd:N``), a thread drains it.

    Unlike a file, a pipe has no path that another process could guess and write to.
    """

    def __init__(self):
        self.read_fd, self.write_fd = os.pipe()
        self._events: list[dict[str, Any]] = []
        self._lock = threading.Lock()
        self._thread = threading.Thread(target=self._drain, daemon=True)

    @property
    def argument(self) -> str:
        return f"fd:{self.write_fd}"

    def started(self) -> None:
        """The writer has started: close our copy of its end and begin draining."""
        os.close(self.write_fd)
        self._thread.start()

    def _drain(self) -> None:
        pending = b""
        while True:
            chunk = os.read(self.read_fd, 65536)
            if not chunk:
                break
            pending += chunk
            end = pending.rfind(b"\n") + 1
            if end:
                events = parse_events(pending[:end])
                pending = pending[end:]
                with self._lock:
                    self._events.extend(events)

    def take(self) -> list[dict[str, Any]]:
        """The events read since the last call."""
        with self._lock:
            events, self._events = self._events, []
        return events

    def close(self) -> list[dict[str, Any]]:
        """Wait for the writer to be gone (its end closed); the events still unread."""
        self._thread.join(timeout=10)
        if not self._thread.is_alive():
            os.close(self.read_fd)
        return self.take()


class EventFile:
    """The :class:`EventPipe` interface over a temporary file (where pipes cannot be inherited)."""

    def __init__(self):
        import tempfile

        self._folder = tempfile.TemporaryDirectory(prefix="labkit-events-")
        self.path = Path(self._folder.name) / "events.jsonl"
        self.write_fd = None
        self._offset = 0

    @property
    def argument(self) -> str:
        return str(self.path)

    def started(self) -> None:
        pass

    def take(self) -> list[dict[str, Any]]:
        events, self._offset = read_events(self.path, self._offset)
        return events

    def close(self) -> list[dict[str, Any]]:
        events = self.take()
        self._folder.cleanup()
        return events


def event_channel() -> EventPipe | EventFile:
    """A pipe on POSIX systems (no path another process could guess), else a temporary file."""
    return EventPipe() if os.name == "posix" else EventFile()
