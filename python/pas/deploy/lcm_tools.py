"""LCM tools for the deployment chain: a local hub, a listener, and lcm-spy with our types.

    python -m pas.lcm_tools hub --port 7700 [--java] [--drop P] [--swap P] [--seed S]
        A tcpq hub on 127.0.0.1:7700; every process then uses --lcm-url tcpq://127.0.0.1:7700 and
        traffic stays on this machine. The default is ``TcpqHub`` below, which speaks the tcpq
        protocol of the lcm library (lcm/lcm_tcpq.c) with TCP_NODELAY and TCP_QUICKACK: the lcm
        wheel's Java hub (lcm.lcm.TCPService, --java) writes every message in several small
        unflushed pieces without TCP_NODELAY and binds every interface, and on this machine
        Nagle's algorithm against delayed ACKs made its driver -> inference -> driver round trip
        take 47-130 ms instead of about 1 ms.

        --drop P and --swap P make it a faulty wire, for testing and for seeing what the driver
        does with a bad link: each published message is dropped with probability P, or held
        back with probability P and sent right after the next message on its channel (the two
        arrive in reverse order; a held message with no successor within 0.5 s goes out late).
        Every subscriber sees the same fate, so a listener sees what the driver sees. --seed
        makes the faults repeatable; on exit (SIGINT, SIGTERM) the hub prints what it relayed,
        dropped and swapped per channel.

    python -m pas.lcm_tools listen --lcm-url tcpq://127.0.0.1:7700 [--duration 10] [--every 1]
        Prints every pas_lcm message through the guarded decoder (one line each, or one per
        channel and period with --quiet), the per-channel rate, and what was rejected and why.

    python -m pas.lcm_tools spy --lcm-url tcpq://127.0.0.1:7700 [--jar build/msgs/pas_lcm_types.jar]
        lcm-spy with the generated Java types on its class path, so it decodes pas_lcm messages.
        The jar is the CMake build's (target pas_lcm_java); without one it is generated with
        lcm-gen --java and compiled with javac into the user cache.

Helpers for tests and scripts: ``free_port()``, ``start_hub(port)`` (returns the process and its
URL after the hub accepts connections; ``drop=``, ``swap=``, ``seed=`` for a faulty wire),
``stop_process(proc)``.
"""

from __future__ import annotations

import argparse
import collections
import hashlib
import os
import random
import re
import selectors
import signal
import socket
import struct
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from pas.deploy import lcm_msgs as M
from pas.resources import current_clone

__all__ = ["free_port", "tcpq_accepts", "lcm_jar", "start_hub", "stop_process", "types_jar", "TcpqHub", "WireFaults",
           "main"]


def _site_root() -> Path:
    import lcm

    return Path(lcm.__file__).resolve().parents[1]


def lcm_jar() -> Path:
    jar = _site_root() / "share" / "java" / "lcm.jar"
    if not jar.is_file():
        raise FileNotFoundError(f"{jar}: the lcm wheel's Java library is missing")
    return jar


_PORTS_GIVEN: set[int] = set()
_FIRST_PORT = 20000  # above Ray's default worker ports, which end at 19999
_PORT_RNG = random.Random()  # seeded by the OS: a test's random.seed does not repeat our ports


def _ephemeral_low(default: int = 32768) -> int:
    """The lowest port of the kernel's ephemeral range (where outgoing connections get theirs)."""
    try:
        with open("/proc/sys/net/ipv4/ip_local_port_range") as f:
            return int(f.read().split()[0])
    except (OSError, ValueError, IndexError):
        return default


def tcpq_accepts(url: str, timeout: float = 0.5) -> bool:
    """Whether the hub of a ``tcpq://HOST:PORT`` URL accepts connections now (True for any other
    provider, which needs no server)."""
    if not url.startswith("tcpq://"):
        return True
    host, _, port = url[len("tcpq://"):].partition("?")[0].rpartition(":")
    try:
        with socket.create_connection((host or "127.0.0.1", int(port)), timeout=timeout):
            return True
    except (OSError, ValueError):
        return False


def free_port() -> int:
    """A TCP port of 127.0.0.1 that nothing is bound to, for a server started next.

    Taken below the ephemeral range, so that no outgoing connection of another process (roscore's
    XML-RPC, a Ray worker) can take it before the server binds it, and above Ray's default worker
    ports (10002-19999); never the same twice in one process (two servers asked for in a row get
    two ports). Falls back to a port the kernel picks when the range leaves no room below it."""
    low = _ephemeral_low()
    for _ in range(200 if low > _FIRST_PORT + 1000 else 0):
        port = _PORT_RNG.randrange(_FIRST_PORT, low)
        if port in _PORTS_GIVEN:
            continue
        with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
            try:
                s.bind(("127.0.0.1", port))
            except OSError:
                continue
        _PORTS_GIVEN.add(port)
        return port
    while True:
        with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
            s.bind(("127.0.0.1", 0))
            port = s.getsockname()[1]
        if port not in _PORTS_GIVEN:
            _PORTS_GIVEN.add(port)
            return port


# ---- the tcpq hub -----------------------------------------------------------------------------

_MAGIC_SERVER, _MAGIC_CLIENT, _VERSION = 0x287617FA, 0x287617FB, 0x0100
_PUBLISH, _SUBSCRIBE, _UNSUBSCRIBE = 1, 2, 3
_MAX_CHANNEL = 255                 # LCM allows 63; a longer one is a broken client
_MAX_DATA = 80 * 1024 * 1024       # larger than any pas_lcm message (64 Mi grid cells)
_MAX_BACKLOG = 16 * 1024 * 1024    # per-client output; beyond, messages are dropped for it


class _Client:
    def __init__(self, sock):
        self.sock = sock
        self.inbuf = bytearray()
        self.out = collections.deque()
        self.out_bytes = 0
        self.greeted = False
        self.subs: dict[str, re.Pattern] = {}
        self.dropped = 0


class WireFaults:
    """What a faulty wire does to the published messages: drop and reorder (no I/O, no clock).

    Per message, in arrival order: dropped with probability ``drop``; else, when no message of
    its channel is held, held back with probability ``swap``; else relayed, followed by the
    message held on its channel, if any (so the two arrive swapped). ``expired(now)`` releases
    holds older than ``max_hold`` seconds (late rather than swapped). Two draws per message from
    ``random.Random(seed)``: the same seed and traffic give the same faults.
    """

    def __init__(self, drop: float = 0.0, swap: float = 0.0, seed: int | None = 0,
                 max_hold: float = 0.5):
        for name, p in (("drop", drop), ("swap", swap)):
            if not 0.0 <= p <= 1.0:
                raise ValueError(f"{name} should be a probability in [0, 1], got {p}")
        self.drop, self.swap, self.max_hold = drop, swap, max_hold
        self.rng = random.Random(seed)
        self.held: dict[str, tuple[bytes, float]] = {}
        self.dropped: collections.Counter = collections.Counter()
        self.swapped: collections.Counter = collections.Counter()

    def admit(self, channel: str, msg: bytes, now: float) -> list[bytes]:
        """The messages to relay now on `channel`, in order, for `msg` arriving at `now`."""
        dropped, held_back = self.rng.random() < self.drop, self.rng.random() < self.swap
        if dropped:
            self.dropped[channel] += 1
            return []
        if channel not in self.held and held_back:
            self.held[channel] = (msg, now)
            self.swapped[channel] += 1
            return []
        held = self.held.pop(channel, None)
        return [msg] if held is None else [msg, held[0]]

    def expired(self, now: float) -> list[tuple[str, bytes]]:
        """(channel, message) of the holds older than max_hold, which are released."""
        out = [(ch, m) for ch, (m, t) in self.held.items() if now - t > self.max_hold]
        for ch, _ in out:
            del self.held[ch]
        return out


class TcpqHub:
    """A single-threaded tcpq hub bound to 127.0.0.1 (see the module docstring).

    Protocol (lcm_tcpq.c): the server sends MAGIC_SERVER, VERSION; the client sends MAGIC_CLIENT,
    VERSION; then messages of big-endian uint32 fields: PUBLISH type, channel length, channel,
    data length, data; SUBSCRIBE / UNSUBSCRIBE type, length, channel regex. A publish is relayed
    to every client with a subscription whose regex matches the whole channel name (the sender
    too, as LCM does). A client that breaks the protocol is disconnected. ``faults``: a
    WireFaults that drops and reorders the publishes (None: a perfect wire).
    """

    def __init__(self, port: int, host: str = "127.0.0.1", faults: WireFaults | None = None):
        self.listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self.listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self.listener.bind((host, port))
        self.listener.listen(16)
        self.listener.setblocking(False)
        self.port = self.listener.getsockname()[1]
        self.sel = selectors.DefaultSelector()
        self.sel.register(self.listener, selectors.EVENT_READ, None)
        self.clients: dict[socket.socket, _Client] = {}
        self.relayed: collections.Counter = collections.Counter()  # messages sent on, by channel
        self.faults = faults
        self.running = True

    def _accept(self):
        sock, _ = self.listener.accept()
        sock.setblocking(False)
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        c = _Client(sock)
        self.clients[sock] = c
        self.sel.register(sock, selectors.EVENT_READ, c)
        self._queue(c, struct.pack(">II", _MAGIC_SERVER, _VERSION))

    def _drop(self, c: _Client):
        self.clients.pop(c.sock, None)
        try:
            self.sel.unregister(c.sock)
        except (KeyError, ValueError):
            pass
        c.sock.close()

    def _queue(self, c: _Client, data: bytes):
        if c.out_bytes + len(data) > _MAX_BACKLOG:
            c.dropped += 1
            return
        if not c.out:  # try at once; queue what the kernel does not take
            try:
                n = c.sock.send(data)
            except BlockingIOError:
                n = 0
            except OSError:
                self._drop(c)
                return
            data = data[n:]
            if not data:
                return
        c.out.append(data)
        c.out_bytes += len(data)
        self.sel.modify(c.sock, selectors.EVENT_READ | selectors.EVENT_WRITE, c)

    def _flush(self, c: _Client):
        while c.out:
            data = c.out[0]
            try:
                n = c.sock.send(data)
            except BlockingIOError:
                return
            except OSError:
                self._drop(c)
                return
            c.out_bytes -= n
            if n < len(data):
                c.out[0] = data[n:]
                return
            c.out.popleft()
        self.sel.modify(c.sock, selectors.EVENT_READ, c)

    def _parse(self, c: _Client) -> bool:
        """Consumes whole messages from c.inbuf; False when the client broke the protocol."""
        buf = c.inbuf
        pos = 0
        if not c.greeted:
            if len(buf) < 8:
                return True
            magic, _ = struct.unpack_from(">II", buf)
            if magic != _MAGIC_CLIENT:
                return False
            c.greeted, pos = True, 8
        while len(buf) - pos >= 8:
            mtype, clen = struct.unpack_from(">II", buf, pos)
            if mtype not in (_PUBLISH, _SUBSCRIBE, _UNSUBSCRIBE) or clen > _MAX_CHANNEL:
                return False
            if mtype == _PUBLISH:
                if len(buf) - pos < 8 + clen + 4:
                    break
                (dlen,) = struct.unpack_from(">I", buf, pos + 8 + clen)
                if dlen > _MAX_DATA:
                    return False
                end = pos + 12 + clen + dlen
                if len(buf) < end:
                    break
                channel = bytes(buf[pos + 8:pos + 8 + clen]).decode("utf-8", "replace")
                msg = bytes(buf[pos:end])
                if self.faults is None:
                    self._relay(channel, msg)
                else:
                    for m in self.faults.admit(channel, msg, time.monotonic()):
                        self._relay(channel, m)
                pos = end
            else:
                end = pos + 8 + clen
                if len(buf) < end:
                    break
                pattern = bytes(buf[pos + 8:end]).decode("utf-8", "replace")
                if mtype == _SUBSCRIBE:
                    try:
                        c.subs[pattern] = re.compile(pattern)
                    except re.error:
                        return False
                else:
                    c.subs.pop(pattern, None)
                pos = end
        del buf[:pos]
        return True

    def _relay(self, channel: str, msg: bytes):
        for other in list(self.clients.values()):
            if any(p.fullmatch(channel) for p in other.subs.values()):
                self._queue(other, msg)
        self.relayed[channel] += 1

    def stats(self) -> str:
        """One line: what was relayed, dropped and swapped, per channel."""
        def per(counter):
            total = sum(counter.values())
            return f"{total}" + (f" ({', '.join(f'{k} {v}' for k, v in sorted(counter.items()))})"
                                 if total else "")
        line = f"relayed {per(self.relayed)}"
        if self.faults is not None:
            line += f", dropped {per(self.faults.dropped)}, swapped {per(self.faults.swapped)}"
        return line

    def _read(self, c: _Client):
        try:
            data = c.sock.recv(1 << 20)
        except BlockingIOError:
            return
        except OSError:
            data = b""
        if not data:
            self._drop(c)
            return
        if hasattr(socket, "TCP_QUICKACK"):  # ack at once, so the client's Nagle never waits
            try:
                c.sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_QUICKACK, 1)
            except OSError:
                pass
        c.inbuf += data
        if len(c.inbuf) > _MAX_DATA + 1024 or not self._parse(c):
            self._drop(c)

    def serve(self, duration: float | None = None):
        end = time.monotonic() + duration if duration else float("inf")
        while self.running and time.monotonic() < end:
            if self.faults is not None:
                for channel, msg in self.faults.expired(time.monotonic()):
                    self._relay(channel, msg)
            held = self.faults is not None and self.faults.held
            for key, mask in self.sel.select(timeout=0.05 if held else 0.2):
                if key.data is None:
                    try:
                        self._accept()
                    except OSError:
                        pass
                    continue
                c = key.data
                if mask & selectors.EVENT_WRITE and c.sock in self.clients:
                    self._flush(c)
                if mask & selectors.EVENT_READ and c.sock in self.clients:
                    self._read(c)
        for c in list(self.clients.values()):
            self._drop(c)
        self.listener.close()


def _serve_hub(port: int, faults: WireFaults | None = None) -> None:
    hub = TcpqHub(port, faults=faults)

    def stop(*_):
        hub.running = False

    signal.signal(signal.SIGTERM, stop)
    signal.signal(signal.SIGINT, stop)
    wire = "" if faults is None else f" (faulty wire: drop {faults.drop:g}, swap {faults.swap:g})"
    print(f"pas.lcm_tools: tcpq hub on 127.0.0.1:{hub.port}{wire}", flush=True)
    hub.serve()
    print(f"pas.lcm_tools: hub {hub.stats()}", flush=True)


def start_hub(port: int | None = None, timeout: float = 15.0, java: bool = False,
              drop: float = 0.0, swap: float = 0.0, seed: int = 0, log=None):
    """Starts a hub process on 127.0.0.1:port; returns (Popen, 'tcpq://127.0.0.1:port').

    drop, swap, seed: a faulty wire (see the module docstring; not with java). log: a file for
    the hub's output (its last line, after stop_process, is the relay and fault counts)."""
    port = port or free_port()
    if java:
        if drop or swap:
            raise ValueError("the Java hub has no faults; drop and swap need ours")
        cmd = ["java", "-Djava.net.preferIPv4Stack=true", "-cp", str(lcm_jar()),
               "lcm.lcm.TCPService", str(port)]
    else:
        cmd = [sys.executable, "-c",
               "import sys; sys.path[:0] = sys.argv[1:2]; from pas.deploy.lcm_tools import main; "
               "sys.exit(main(sys.argv[2:]))", str(Path(__file__).resolve().parents[2]), "hub",
               "--port", str(port), "--drop", str(drop), "--swap", str(swap), "--seed", str(seed)]
    out = log if log is not None else subprocess.DEVNULL
    proc = subprocess.Popen(cmd, stdout=out, stderr=subprocess.STDOUT if log else out)
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if proc.poll() is not None:
            raise RuntimeError(f"lcm hub exited with {proc.returncode} (port {port} taken?)")
        url = f"tcpq://127.0.0.1:{port}"
        if tcpq_accepts(url, timeout=0.2):
            return proc, url
        time.sleep(0.05)
    stop_process(proc)
    raise RuntimeError(f"lcm hub did not accept connections on port {port} within {timeout} s")


def stop_process(proc, timeout: float = 5.0) -> None:
    """SIGTERM, then SIGKILL after `timeout`; by PID only."""
    if proc is None or proc.poll() is not None:
        return
    proc.terminate()
    try:
        proc.wait(timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait(timeout)


def types_jar(explicit: str | None = None) -> Path:
    """The pas_lcm Java types: `explicit`, a CMake build's jar, or one compiled into the cache."""
    if explicit:
        return Path(explicit)
    clone = current_clone()
    builds = sorted(clone.glob("build*/msgs/pas_lcm_types.jar"),
                    key=lambda p: p.stat().st_mtime) if clone is not None else []
    if builds:
        return builds[-1]
    files = M._lcm_files()
    if not files:
        raise FileNotFoundError("no LCM message definitions (msgs/*.lcm) in this clone or among "
                                "pas's shipped files: reinstall pas")
    digest = hashlib.sha256(b"".join(f.read_bytes() for f in files)).hexdigest()[:16]
    cache = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "pas" / "lcmjava"
    jar = cache / f"pas_lcm_types-{digest}.jar"
    if jar.is_file():
        return jar
    cache.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=cache) as tmp:
        src, cls = Path(tmp, "src"), Path(tmp, "classes")
        subprocess.run([M._lcm_gen(), "--java", "--jpath", str(src), *map(str, files)],
                       check=True, timeout=60)
        subprocess.run(["javac", "-nowarn", "-cp", str(lcm_jar()), "-d", str(cls),
                        *map(str, src.rglob("*.java"))], check=True, timeout=120)
        part = Path(tmp, "types.jar")
        subprocess.run(["jar", "cf", str(part), "-C", str(cls), "."], check=True, timeout=60)
        os.replace(part, jar)
    return jar


def _describe(name: str, m) -> str:
    if name == "observation_t":
        return (f"seq {m.seq} ep {m.episode_id} kin {m.kinematics} pos ({m.x:.2f}, {m.y:.2f}) "
                f"th {m.theta:.2f} v ({m.vx:.2f}, {m.vy:.2f}) goal ({m.goal_x:.2f}, "
                f"{m.goal_y:.2f}) obs-orca ({m.obs_orca_action[0]:.3f}, "
                f"{m.obs_orca_action[1]:.3f}) grid {m.num_frames}x{m.rows}x{m.cols}")
    if name == "velocity_cmd_t":
        vals = f"v {m.v:.3f} omega {m.omega:.3f}" if m.kinematics else \
            f"vx {m.vx:.3f} vy {m.vy:.3f}"
        return (f"seq {m.seq} {vals} answers obs {m.obs_seq} (ep {m.episode_id}) "
                f"inference {m.inference_ms:.1f} ms")
    return (f"seq {m.seq} state {m.state} answered {m.answered} skipped {m.skipped} rejected "
            f"{m.rejected} latency p50 {m.latency_p50_ms:.1f} p99 {m.latency_p99_ms:.1f} ms")


def listen(url: str, duration: float | None, every: float, quiet: bool, out=sys.stdout) -> dict:
    import lcm

    lc = lcm.LCM(url)
    counts: collections.Counter = collections.Counter()
    window: collections.Counter = collections.Counter()
    rejects = M.RejectCounter()

    def handler(channel, data):
        try:
            name, msg = M.decode_any(data)
        except M.MessageRejected as e:
            rejects.add(e.reason)
            print(f"{time.time():.3f} {channel}: REJECTED {e}", file=out, flush=True)
            return
        except Exception as e:  # noqa: BLE001
            rejects.add("decoder_error")
            print(f"{time.time():.3f} {channel}: REJECTED {e!r}", file=out, flush=True)
            return
        counts[channel] += 1
        window[channel] += 1
        if not quiet:
            print(f"{time.time():.3f} {channel} {name}: {_describe(name, msg)}", file=out,
                  flush=True)

    lc.subscribe(".*", handler)
    start = last = time.monotonic()
    end = start + duration if duration else float("inf")
    while time.monotonic() < end:
        lc.handle_timeout(100)
        now = time.monotonic()
        if now - last >= every:
            rates = ", ".join(f"{c} {n / (now - last):.1f} Hz" for c, n in sorted(window.items()))
            print(f"-- rates: {rates or 'silence'}; rejected {rejects.total} "
                  f"{dict(rejects.by_reason) if rejects.total else ''}", file=out, flush=True)
            window.clear()
            last = now
    return {"counts": dict(counts), "rejected": dict(rejects.by_reason)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m pas.lcm_tools", description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    h = sub.add_parser("hub", help="run a tcpq hub on 127.0.0.1 (optionally a faulty wire)")
    h.add_argument("--port", type=int, default=7700)
    h.add_argument("--java", action="store_true",
                   help="run the lcm wheel's Java hub instead (slower, binds every interface)")
    h.add_argument("--drop", type=float, default=0.0, metavar="P",
                   help="drop each published message with probability P (default 0)")
    h.add_argument("--swap", type=float, default=0.0, metavar="P",
                   help="hold a message back with probability P and send it after the next one "
                        "on its channel: the two arrive in reverse order (default 0)")
    h.add_argument("--seed", type=int, default=0,
                   help="seed of the drop and swap draws (default 0: repeatable)")
    li = sub.add_parser("listen", help="print decoded messages and rates")
    li.add_argument("--lcm-url", default="tcpq://127.0.0.1:7700")
    li.add_argument("--duration", type=float, default=None, help="stop after this many s")
    li.add_argument("--every", type=float, default=1.0, help="rate report period [s]")
    li.add_argument("--quiet", action="store_true", help="rates only")
    sp = sub.add_parser("spy", help="lcm-spy with the pas_lcm Java types")
    sp.add_argument("--lcm-url", default="tcpq://127.0.0.1:7700")
    sp.add_argument("--jar", default=None, help="types jar (default: build*/msgs/ or generated)")
    sub.add_parser("gen-jar", help="print the path of the pas_lcm types jar (building it)")
    args = ap.parse_args(argv)
    if args.cmd == "hub":
        if args.drop or args.swap:
            if args.java:
                ap.error("--drop and --swap need our hub, not --java")
            try:
                faults = WireFaults(args.drop, args.swap, args.seed)
            except ValueError as e:
                ap.error(str(e))
            _serve_hub(args.port, faults)
            return 0
        if args.java:
            os.execvp("java", ["java", "-Djava.net.preferIPv4Stack=true", "-cp", str(lcm_jar()),
                               "lcm.lcm.TCPService", str(args.port)])
        _serve_hub(args.port)
        return 0
    if args.cmd == "listen":
        try:
            listen(args.lcm_url, args.duration, args.every, args.quiet)
        except KeyboardInterrupt:
            pass
        return 0
    try:
        jar = types_jar(getattr(args, "jar", None))
    except (OSError, subprocess.SubprocessError) as e:
        print(f"lcm_tools {args.cmd}: cannot build the pas_lcm types jar: {e}", file=sys.stderr)
        return 1
    if args.cmd == "gen-jar":
        print(jar)
        return 0
    env = dict(os.environ)
    env["CLASSPATH"] = f"{jar}:{env['CLASSPATH']}" if env.get("CLASSPATH") else str(jar)
    spy = _site_root() / "bin" / "lcm-spy"
    os.execve(str(spy), [str(spy), f"--lcm-url={args.lcm_url}"], env)
    return 0
