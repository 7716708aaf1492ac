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
from pathlib import Path
from typing import Any

__all__ = ["EventWriter", "read_events"]


class EventWriter:
    """Appends events to a stream file."""

    def __init__(self, path: str | os.PathLike):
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
    events = []
    for raw in data[:end].splitlines():
        try:
            event = json.loads(raw)
        except (json.JSONDecodeError, UnicodeDecodeError):
            continue
        if isinstance(event, dict) and isinstance(event.get("event"), str):
            events.append(event)
    return events, offset + end
