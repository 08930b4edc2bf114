"""The pas_lcm message types for Python, and guarded decoders for everything that arrives.

Where the generated package comes from (generated code is a build product, never committed):

1. ``import pas_lcm`` (a wheel built with lcm present installs it beside ``pas``), when its types
   have the fields of this pas's ``msgs/*.lcm`` (one of another version of pas is passed over);
2. the folder in ``$PAS_LCMTYPES_PATH`` (e.g. ``build/msgs/python`` of a CMake build);
3. ``build*/msgs/python`` of this source checkout;
4. an on-demand ``lcm-gen --python`` run on this checkout's ``msgs/*.lcm`` into
   ``$XDG_CACHE_HOME/pas/lcmtypes/<hash of the .lcm files>`` (atomic: other processes see the old
   folder or the whole new one).

Guarded decoding (RELIABILITY: LCM's fingerprint checks the schema, not integrity; lcm-gen's
Python decode raises ``struct.error`` on truncation and accepts trailing bytes): the fingerprint,
the exact size and every length are checked against the buffer before anything is decoded or
allocated, then the meaning (schema version, finite values, ranges). A rejected message raises
``MessageRejected`` with a short reason; ``RejectCounter`` counts reasons.
"""

from __future__ import annotations

import collections
import hashlib
import importlib
import math
import os
import re
import shutil
import struct
import subprocess
import sys
import tempfile
from pathlib import Path

from pas.resources import current_clone, data_dir

__all__ = [
    "SCHEMA_VERSION", "OBSERVATION_V1_FINGERPRINT", "OBS_CHANNEL", "CMD_CHANNEL", "HEARTBEAT_CHANNEL", "MAX_GRID_CELLS",
    "KIN_HOLONOMIC", "KIN_UNICYCLE", "types", "MessageRejected", "RejectCounter",
    "decode_observation", "decode_velocity_cmd", "decode_heartbeat", "decode_any",
]

SCHEMA_VERSION = 2  # of the message set (msgs/*.lcm): 2 since observation_t carries obs_orca_action
# observation_t's fingerprint in version 1 (before obs_orca_action): rejected as "schema_version",
# so that an old driver or replay log is named as such rather than as an unknown type
OBSERVATION_V1_FINGERPRINT = bytes.fromhex("11b62bbf710401dc")
OBS_CHANNEL = "PAS_OBSERVATION"
CMD_CHANNEL = "PAS_VELOCITY_CMD"
HEARTBEAT_CHANNEL = "PAS_HEARTBEAT"
KIN_HOLONOMIC, KIN_UNICYCLE = 0, 1
MAX_GRID_CELLS = 64 * 1024 * 1024  # 64 frames of 1024 x 1024, the config's upper bounds
MAX_ABS_POSITION = 1e5             # [m] anything farther is a corrupt message
MAX_ABS_SPEED = 100.0              # [m/s], [rad/s]

_TYPE_NAMES = ("observation_t", "velocity_cmd_t", "heartbeat_t")


class MessageRejected(ValueError):
    """A received message failed the guarded decode; ``reason`` is a short tag."""

    def __init__(self, reason: str, detail: str = ""):
        super().__init__(f"{reason}: {detail}" if detail else reason)
        self.reason = reason


class RejectCounter:
    """Counts rejected messages by reason."""

    def __init__(self):
        self.by_reason: collections.Counter = collections.Counter()

    def add(self, reason: str) -> None:
        self.by_reason[reason] += 1

    @property
    def total(self) -> int:
        return sum(self.by_reason.values())

    def __repr__(self) -> str:
        return f"RejectCounter(total={self.total}, {dict(self.by_reason)})"


# ---- finding or generating the package ----------------------------------------------------------


def _lcm_files() -> list[Path]:
    """The message definitions: the current clone's msgs/ when there is one, else the shipped ones
    (pas.resources)."""
    clone = current_clone()
    folder = clone / "msgs" if clone is not None else data_dir() / "msgs"
    return sorted(folder.glob("*.lcm"))


def _lcm_gen() -> str:
    exe = shutil.which("lcm-gen")
    if exe:
        return exe
    import lcm  # the wheel keeps its binaries in <site-packages>/bin

    cand = Path(lcm.__file__).resolve().parents[1] / "bin" / "lcm-gen"
    if cand.is_file():
        return str(cand)
    raise RuntimeError("lcm-gen not found: install the lcm package (pip install lcm==1.5.3)")


def _generate_into_cache() -> Path:
    files = _lcm_files()
    if not files:
        raise ImportError("pas_lcm is not importable and no msgs/*.lcm in this clone or among "
                          "pas's shipped files; "
                          "build with CMake (PAS_LCMTYPES_PATH=<build>/msgs/python) or install "
                          "a wheel built with lcm")
    digest = hashlib.sha256(b"".join(f.name.encode() + f.read_bytes() for f in files)).hexdigest()
    cache = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "pas" / "lcmtypes"
    dest = cache / digest[:16]
    if (dest / "pas_lcm" / "__init__.py").is_file():
        return dest
    cache.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(dir=cache, prefix=".gen-"))
    try:
        subprocess.run([_lcm_gen(), "--python", "--ppath", str(tmp), *map(str, files)],
                       check=True, capture_output=True, timeout=60)
        try:
            os.rename(tmp, dest)
        except OSError:  # another process won the race: its folder is complete
            shutil.rmtree(tmp, ignore_errors=True)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return dest


def _candidate_dirs() -> list[Path]:
    out = []
    if os.environ.get("PAS_LCMTYPES_PATH"):
        out.append(Path(os.environ["PAS_LCMTYPES_PATH"]))
    clone = current_clone()
    if clone is not None:
        out += sorted(clone.glob("build*/msgs/python"))
    return out


def _up_to_date(folder: Path) -> bool:
    """A build-tree package is used only when it holds every type and is newer than msgs/."""
    pkg = folder / "pas_lcm"
    if not all((pkg / f"{t}.py").is_file() for t in _TYPE_NAMES):
        return False
    newest_src = max((f.stat().st_mtime for f in _lcm_files()), default=0.0)
    return all((pkg / f"{t}.py").stat().st_mtime >= newest_src for t in _TYPE_NAMES)


_COMMENT = re.compile(r"//[^\n]*|/\*.*?\*/", re.S)
_STRUCT = re.compile(r"struct\s+(\w+)\s*\{(.*?)\}", re.S)
_FIELD = re.compile(r"([A-Za-z_][\w.]*)\s+([A-Za-z_]\w*)\s*(?:\[[^\]]*\]\s*)*;")


def _definitions() -> dict:
    """{type name: [(field, type), ...]} of the message files this pas reads (``_lcm_files``)."""
    out = {}
    for f in _lcm_files():
        for name, body in _STRUCT.findall(_COMMENT.sub("", f.read_text())):
            out[name] = _FIELD.findall(body)
    return out


def _fits_definitions(pkg) -> bool:
    """Whether a generated package has every type with the fields, in order and of the types, of
    this pas's message files (an installed pas_lcm of another version of pas has not)."""
    for name, fields in _definitions().items():
        cls = getattr(pkg, name, None)
        if cls is None or list(zip(cls.__typenames__, cls.__slots__)) != fields:
            return False
    return True


def _load_package():
    try:
        pkg = importlib.import_module("pas_lcm")
    except ImportError:
        pkg = None
    if pkg is not None:
        if _fits_definitions(pkg):
            return pkg
        # Generated from other message files (an older pas installed beside this one): passed
        # over, so that this pas never speaks another schema than its own.
        for name in [m for m in sys.modules if m == "pas_lcm" or m.startswith("pas_lcm.")]:
            del sys.modules[name]
    for folder in _candidate_dirs():
        if _up_to_date(folder):
            break
    else:
        folder = _generate_into_cache()
    sys.path.insert(0, str(folder))
    try:
        return importlib.import_module("pas_lcm")
    finally:
        sys.path.remove(str(folder))


class _Types:
    """Lazy access: ``types.observation_t`` etc. (generation happens on first use)."""

    _pkg = None

    def __getattr__(self, name):
        if _Types._pkg is None:
            _Types._pkg = _load_package()
        return getattr(_Types._pkg, name)


types = _Types()


# ---- guarded decoders ---------------------------------------------------------------------------


_FIXED_SIZES: dict = {}


def _fixed_size(cls) -> int:
    """Encoded size of a type with all variable arrays empty (fingerprint included)."""
    size = _FIXED_SIZES.get(cls)
    if size is None:
        inst = cls()
        for name, typ, dims in zip(cls.__slots__, cls.__typenames__, cls.__dimensions__):
            if dims and all(isinstance(d, int) for d in dims):  # fixed arrays: full length
                n = 1
                for d in dims:
                    n *= d
                setattr(inst, name, bytes(n) if typ == "byte" else [0] * n)
        size = _FIXED_SIZES[cls] = len(inst.encode())
    return size


def _check_frame(data, cls, exact: int | None) -> None:
    if not isinstance(data, (bytes, bytearray, memoryview)):
        raise MessageRejected("not_bytes", type(data).__name__)
    if len(data) < 8:
        raise MessageRejected("truncated", f"{len(data)} bytes")
    if bytes(data[:8]) != cls._get_packed_fingerprint():
        raise MessageRejected("wrong_type", "fingerprint mismatch")
    if exact is not None and len(data) != exact:
        raise MessageRejected("bad_size", f"{len(data)} bytes, expected {exact}")


def _finite(msg, names) -> None:
    for n in names:
        v = getattr(msg, n)
        if not math.isfinite(v):
            raise MessageRejected("non_finite", n)


def _common(msg) -> None:
    if msg.schema_version != SCHEMA_VERSION:
        raise MessageRejected("schema_version", f"{msg.schema_version} != {SCHEMA_VERSION}")
    if msg.seq < 1:
        raise MessageRejected("out_of_range", f"seq {msg.seq}")
    if msg.utime < 0:
        raise MessageRejected("out_of_range", f"utime {msg.utime}")
    if msg.kinematics not in (KIN_HOLONOMIC, KIN_UNICYCLE):
        raise MessageRejected("out_of_range", f"kinematics {msg.kinematics}")


_OBS_GRID_LENGTH = struct.Struct(">i")


def decode_observation(data):
    """observation_t from raw bytes, or ``MessageRejected``."""
    cls = types.observation_t
    header = _fixed_size(cls)
    if isinstance(data, (bytes, bytearray, memoryview)) and \
            bytes(data[:8]) == OBSERVATION_V1_FINGERPRINT:
        raise MessageRejected("schema_version", f"observation_t of version 1 (no obs_orca_action); "
                                                f"this pas reads version {SCHEMA_VERSION}: update "
                                                f"the driver (or re-make the replay log)")
    _check_frame(data, cls, None)
    if len(data) < header:
        raise MessageRejected("truncated", f"{len(data)} bytes, header is {header}")
    (n,) = _OBS_GRID_LENGTH.unpack_from(data, header - 4)  # num_cells closes the header
    if n < 0 or n > MAX_GRID_CELLS:
        raise MessageRejected("bad_length", f"num_cells {n}")
    if len(data) != header + n:
        raise MessageRejected("bad_size", f"{len(data)} bytes, expected {header + n}")
    msg = cls.decode(bytes(data))
    _common(msg)
    _finite(msg, ("x", "y", "theta", "vx", "vy", "v", "omega", "goal_x", "goal_y", "time_step",
                  "resolution"))
    for name in ("x", "y", "goal_x", "goal_y"):
        if abs(getattr(msg, name)) > MAX_ABS_POSITION:
            raise MessageRejected("out_of_range", name)
    for name in ("vx", "vy", "v", "omega"):
        if abs(getattr(msg, name)) > MAX_ABS_SPEED:
            raise MessageRejected("out_of_range", name)
    for a in msg.obs_orca_action:  # [m/s] or (dv [m/s], dtheta [rad])
        if not math.isfinite(a):
            raise MessageRejected("non_finite", "obs_orca_action")
        if abs(a) > MAX_ABS_SPEED:
            raise MessageRejected("out_of_range", "obs_orca_action")
    if not 0 < msg.time_step <= 10 or not 0 < msg.resolution <= 10:
        raise MessageRejected("out_of_range", "time_step or resolution")
    if not (1 <= msg.num_frames <= 64 and 8 <= msg.rows <= 1024 and 8 <= msg.cols <= 1024):
        raise MessageRejected("out_of_range", f"grid {msg.num_frames}x{msg.rows}x{msg.cols}")
    if msg.num_frames * msg.rows * msg.cols != n:
        raise MessageRejected("bad_length", "num_cells != num_frames * rows * cols")
    if bytes(msg.grid).translate(None, b"\x00\x01\x02"):
        raise MessageRejected("out_of_range", "grid code > 2")
    return msg


def decode_velocity_cmd(data):
    """velocity_cmd_t from raw bytes, or ``MessageRejected``."""
    cls = types.velocity_cmd_t
    _check_frame(data, cls, _fixed_size(cls))
    msg = cls.decode(bytes(data))
    _common(msg)
    _finite(msg, ("vx", "vy", "v", "omega", "inference_ms"))
    for name in ("vx", "vy", "v", "omega"):
        if abs(getattr(msg, name)) > MAX_ABS_SPEED:
            raise MessageRejected("out_of_range", name)
    if msg.obs_seq < 1 or msg.obs_utime < 0:
        raise MessageRejected("out_of_range", "obs_seq or obs_utime")
    return msg


def decode_heartbeat(data):
    """heartbeat_t from raw bytes, or ``MessageRejected``."""
    cls = types.heartbeat_t
    _check_frame(data, cls, _fixed_size(cls))
    msg = cls.decode(bytes(data))
    _common(msg)
    if msg.state not in (0, 1, 2, 3):
        raise MessageRejected("out_of_range", f"state {msg.state}")
    if min(msg.answered, msg.skipped, msg.rejected) < 0:
        raise MessageRejected("out_of_range", "negative counter")
    _finite(msg, ("latency_p50_ms", "latency_p99_ms", "latency_max_ms"))
    return msg


_DECODERS = {
    "observation_t": decode_observation,
    "velocity_cmd_t": decode_velocity_cmd,
    "heartbeat_t": decode_heartbeat,
}


def decode_any(data):
    """(type name, message) for any pas_lcm type, picked by fingerprint; else ``MessageRejected``."""
    if not isinstance(data, (bytes, bytearray, memoryview)) or len(data) < 8:
        raise MessageRejected("truncated", "shorter than a fingerprint")
    fp = bytes(data[:8])
    if fp == OBSERVATION_V1_FINGERPRINT:
        return "observation_t", decode_observation(data)  # rejected, naming the version
    for name, dec in _DECODERS.items():
        if getattr(types, name)._get_packed_fingerprint() == fp:
            return name, dec(data)
    raise MessageRejected("wrong_type", "unknown fingerprint")
