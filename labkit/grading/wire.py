"""The wire between the grader and a student worker: framed messages, safe values.

Two directions, two formats:

- **grader → worker**: pickle (the grader is the trusted side; the worker may
  unpickle what it likes). Framed as an 8-byte length and the payload.
- **worker → grader**: never pickle. A message is a JSON header and raw
  binary blobs (numeric numpy arrays), framed as a 4-byte header length, the
  header, then the blobs whose lengths the header lists. :func:`decode_value`
  rebuilds only plain values — ``None``, ``bool``, ``int``, ``float``, ``str``,
  ``list``, ``tuple``, ``dict``, numeric arrays, and the library's return
  types registered in :mod:`labkit.returns` (e.g. a planner's ``Path``, rebuilt
  by its own checked constructor from plain parts) — so nothing the submission
  returns can run code or fake equality in the grader.

Encoded values (:func:`encode_value`) are JSON trees in which an object is
always a tag: ``{"$nd": i, "dtype": "<f8", "shape": [4, 4]}`` (blob ``i``),
``{"$tuple": [...]}``, ``{"$dict": [[key, value], ...]}``, ``{"$ret": [tag, [part, ...]]}``.
"""

from __future__ import annotations

import json
import math
import os
import struct
from collections.abc import Callable
from typing import Any

import numpy as np

from labkit import returns

__all__ = [
    "MAX_HEADER",
    "MAX_MESSAGE",
    "ND_TAG",
    "EncodeError",
    "FrameReader",
    "WireError",
    "decode_value",
    "encode_value",
    "pack_arrays",
    "read_exact",
    "read_message",
    "read_pickled",
    "unpack_arrays",
    "write_message",
    "write_pickled",
]

#: largest JSON header the grader accepts (bytes)
MAX_HEADER = 16 * 2**20
#: largest message (header and blobs) the grader accepts (bytes)
MAX_MESSAGE = 512 * 2**20
#: deepest nesting of returned containers
MAX_DEPTH = 32
_ARRAY_KINDS = "biufc"  # bool, int, unsigned, float, complex


class WireError(Exception):
    """A malformed message from the worker (the submission's fault, or a dead worker)."""


class EncodeError(TypeError):
    """A value cannot be sent to the grader; the message says what was expected."""


# ------------------------------------------------------------------ framing
class FrameReader:
    """Reads frames from a pipe with as few system calls as possible (one per frame, usually)."""

    def __init__(self, fd: int):
        self.fd = fd
        self._buffer = bytearray()

    def pending(self) -> bool:
        """Whether bytes already read wait in the buffer."""
        return bool(self._buffer)

    def read_exact(self, size: int) -> bytes:
        """``size`` bytes; ``EOFError`` if the pipe closes first."""
        while len(self._buffer) < size:
            chunk = os.read(self.fd, max(1 << 16, min(size - len(self._buffer), 1 << 24)))
            if not chunk:
                raise EOFError("the pipe was closed")
            self._buffer += chunk
        data = bytes(self._buffer[:size])
        del self._buffer[:size]
        return data


def read_exact(reader: FrameReader, size: int) -> bytes:
    """``size`` bytes from ``reader``; ``EOFError`` if its pipe closes first."""
    return reader.read_exact(size)


def _write_all(fd: int, data: bytes | memoryview) -> None:
    view = memoryview(data)
    while view:
        view = view[os.write(fd, view) :]


def write_pickled(fd: int, payload: bytes) -> None:
    """One grader → worker frame."""
    _write_all(fd, struct.pack("!Q", len(payload)) + payload)


def read_pickled(reader: FrameReader) -> bytes:
    """One grader → worker frame (read by the worker)."""
    (size,) = struct.unpack("!Q", reader.read_exact(8))
    return reader.read_exact(size)


def write_message(fd: int, header: dict, blobs: list[bytes] = ()) -> None:
    """One worker → grader frame: ``header`` (JSON) and ``blobs``, in one write."""
    header = {**header, "$blobs": [len(b) for b in blobs]}
    text = json.dumps(header, separators=(",", ":")).encode()
    _write_all(fd, b"".join([struct.pack("!I", len(text)), text, *blobs]))


def read_message(reader: FrameReader) -> tuple[dict, list[bytes]]:
    """One worker → grader frame, checked for size and shape (``WireError`` otherwise)."""
    (size,) = struct.unpack("!I", reader.read_exact(4))
    if size > MAX_HEADER:
        raise WireError(f"a message header of {size} bytes (at most {MAX_HEADER})")
    try:
        header = json.loads(reader.read_exact(size))
    except (ValueError, RecursionError) as error:
        raise WireError(f"a message that is not JSON ({error})") from None
    if not isinstance(header, dict):
        raise WireError("a message that is not a JSON object")
    lengths = header.pop("$blobs", None)
    if not isinstance(lengths, list) or not all(type(n) is int and n >= 0 for n in lengths):
        raise WireError("a message without a valid blob list")
    if sum(lengths) + size > MAX_MESSAGE:
        raise WireError(f"a message of more than {MAX_MESSAGE // 2**20} MB")
    return header, [reader.read_exact(n) for n in lengths]


# ------------------------------------------------------------------- values
def encode_value(
    value: Any, blobs: list[bytes], depth: int = 0, hook: Callable[[Any], Any] | None = None
) -> Any:
    """``value`` as a JSON tree with its arrays appended to ``blobs`` (run by the worker).

    Raises :class:`EncodeError` for anything but plain values and numeric arrays, unless
    ``hook(value)`` returns a JSON tree for it (``{"$obj": tree}`` is sent).
    """
    if depth > MAX_DEPTH:
        raise EncodeError(f"the value is nested more than {MAX_DEPTH} levels deep")
    if value is None or isinstance(value, bool | str):
        return value if not isinstance(value, str) else str.__str__(value)
    if isinstance(value, int):
        return int.__int__(value)
    if isinstance(value, float):
        return float.__float__(value)
    if isinstance(value, np.ndarray | np.generic):
        array = np.asarray(value)
        if array.dtype.kind not in _ARRAY_KINDS or array.dtype.fields is not None:
            raise EncodeError(
                f"an array of dtype {array.dtype} (expected numbers: bool, int, float or complex)"
            )
        if isinstance(value, np.generic) and array.ndim == 0:
            return encode_value(array.item(), blobs, depth, hook)
        array = np.ascontiguousarray(array)
        if array.dtype.byteorder == ">":
            array = array.astype(array.dtype.newbyteorder("<"))
        blobs.append(array.tobytes())
        return {"$nd": len(blobs) - 1, "dtype": array.dtype.str, "shape": list(array.shape)}
    if isinstance(value, list):
        return [encode_value(v, blobs, depth + 1, hook) for v in value]
    if isinstance(value, tuple):
        return {"$tuple": [encode_value(v, blobs, depth + 1, hook) for v in value]}
    if isinstance(value, dict):
        return {
            "$dict": [
                [encode_value(k, blobs, depth + 1, hook), encode_value(v, blobs, depth + 1, hook)]
                for k, v in value.items()
            ]
        }
    registered = returns.by_value(value)
    if registered is not None:
        parts = registered.to_plain(value)
        return {"$ret": [registered.tag, [encode_value(p, blobs, depth + 1, hook) for p in parts]]}
    if hook is not None:  # e.g. the worker's handles for the submission's own objects
        tree = hook(value)
        if tree is not None:
            return {"$obj": tree}
    module = type(value).__module__.removeprefix("_labkit_student_")  # the student's modules
    raise EncodeError(
        f"a {module}.{type(value).__qualname__} (expected None, numbers, strings, "
        "numpy arrays, or lists, tuples and dicts of them)"
    )


_dtypes: dict[str, np.dtype] = {}
#: marks a numeric array packed as ``(ND_TAG, dtype, shape, bytes)`` in a grader → worker request
ND_TAG = "\x00labkit-ndarray"


def pack_arrays(value: Any, depth: int = 0) -> Any:
    """``value`` with its numeric numpy arrays (in lists, tuples and dicts too) swapped for
    packed tuples, which pickle several times faster (see :func:`unpack_arrays`)."""
    kind = type(value)
    if kind is np.ndarray and value.dtype.kind in _ARRAY_KINDS and value.dtype.fields is None:
        return (ND_TAG, value.dtype.str, value.shape, value.tobytes())
    if depth > 3:
        return value
    if kind is list:
        return [pack_arrays(v, depth + 1) for v in value]
    if kind is tuple:
        return tuple(pack_arrays(v, depth + 1) for v in value)
    if kind is dict:
        return {k: pack_arrays(v, depth + 1) for k, v in value.items()}
    return value


def unpack_arrays(value: Any, depth: int = 0) -> Any:
    """The inverse of :func:`pack_arrays` (run by the worker): writeable arrays again."""
    kind = type(value)
    if kind is tuple and len(value) == 4 and value[0] == ND_TAG:
        return np.frombuffer(value[3], dtype=value[1]).reshape(value[2]).copy()
    if depth > 3:
        return value
    if kind is list:
        return [unpack_arrays(v, depth + 1) for v in value]
    if kind is tuple:
        return tuple(unpack_arrays(v, depth + 1) for v in value)
    if kind is dict:
        return {k: unpack_arrays(v, depth + 1) for k, v in value.items()}
    return value


def _hashable(key: Any) -> Any:
    if isinstance(key, np.ndarray | list | dict):
        raise WireError("a dict key that is an array, list or dict")
    return key


def decode_value(
    tree: Any, blobs: list[bytes], depth: int = 0, objects: Callable[[Any], Any] | None = None
) -> Any:
    """The plain value that :func:`encode_value` encoded (run by the grader; trusts nothing)."""
    if depth > MAX_DEPTH + 2:
        raise WireError("a value nested too deeply")
    if tree is None or type(tree) in (bool, int, float, str):
        return tree
    if type(tree) is list:
        return [decode_value(v, blobs, depth + 1, objects) for v in tree]
    if type(tree) is not dict:
        raise WireError(f"a value of JSON type {type(tree).__name__}")
    if "$nd" in tree:
        index, dtype, shape = tree.get("$nd"), tree.get("dtype"), tree.get("shape")
        if type(index) is not int or not 0 <= index < len(blobs) or type(dtype) is not str:
            raise WireError("an array without a valid blob or dtype")
        try:
            dtype = _dtypes.get(dtype) or _dtypes.setdefault(dtype, np.dtype(dtype))
        except TypeError:
            raise WireError(f"an array of unknown dtype {tree.get('dtype')!r}") from None
        if dtype.kind not in _ARRAY_KINDS or dtype.fields is not None or dtype.hasobject:
            raise WireError(f"an array of dtype {dtype}")
        if type(shape) is not list or not all(type(n) is int and n >= 0 for n in shape):
            raise WireError("an array with an invalid shape")
        blob = blobs[index]
        if math.prod(shape) * dtype.itemsize != len(blob):
            raise WireError("an array whose data does not match its shape")
        return np.frombuffer(blob, dtype=dtype).reshape(shape).copy()
    if set(tree) == {"$tuple"} and type(tree["$tuple"]) is list:
        return tuple(decode_value(v, blobs, depth + 1, objects) for v in tree["$tuple"])
    if set(tree) == {"$dict"} and type(tree["$dict"]) is list:
        out = {}
        for pair in tree["$dict"]:
            if type(pair) is not list or len(pair) != 2:
                raise WireError("a dict entry that is not a pair")
            key = _hashable(decode_value(pair[0], blobs, depth + 1, objects))
            try:
                out[key] = decode_value(pair[1], blobs, depth + 1, objects)
            except TypeError:
                raise WireError("a dict key that cannot be hashed") from None
        return out
    if set(tree) == {"$ret"} and type(tree["$ret"]) is list and len(tree["$ret"]) == 2:
        tag, parts = tree["$ret"]
        registered = returns.by_tag(tag) if type(tag) is str else None
        if registered is None or type(parts) is not list:
            raise WireError(f"a value of unknown library type {str(tag)[:50]!r}")
        plain = [decode_value(p, blobs, depth + 1, objects) for p in parts]
        try:
            return registered.from_plain(*plain)
        except (TypeError, ValueError) as error:
            raise WireError(f"a malformed {registered.cls.__qualname__} ({error})") from None
    if set(tree) == {"$obj"} and objects is not None:
        return objects(tree["$obj"])
    raise WireError(f"an object with keys {sorted(tree)[:5]}")
