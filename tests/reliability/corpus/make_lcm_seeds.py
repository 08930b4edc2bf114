"""Writes the LCM seed corpus: valid messages of each type plus hand-made hostile ones.

Run from the repository root:  PYTHONPATH=python:tests/reliability python tests/reliability/corpus/make_lcm_seeds.py
The files are committed (corpus/lcm/<type>/seed-*); fuzzers add regression crashers beside them
(crash-*). Both the Python fuzz test and the libFuzzer harness read these folders.
"""

import math
import struct
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from lcm_mutator import CORPUS, make_command, make_heartbeat, make_observation, valid_seeds  # noqa

from pas.deploy import lcm_msgs as M  # noqa: E402


def main():
    seeds = valid_seeds(M)
    obs = make_observation(M).encode()
    header = M._fixed_size(M.types.observation_t)
    hostile = {"observation_t": [], "velocity_cmd_t": [], "heartbeat_t": []}
    for n in (2**31 - 1, -1, -(2**31), 65):  # lengths that lie about the buffer
        b = bytearray(obs)
        struct.pack_into(">i", b, header - 4, n)
        hostile["observation_t"].append(bytes(b))
    hostile["observation_t"] += [obs[:header], obs[:header - 1], obs + b"\0", obs[:8]]
    o = make_observation(M)
    o.x = math.nan
    hostile["observation_t"].append(o.encode())
    o = make_observation(M)
    o.rows = 9  # dims inconsistent with num_cells
    hostile["observation_t"].append(o.encode())
    cmd = make_command(M).encode()
    hostile["velocity_cmd_t"] += [cmd[:-1], cmd + b"\0", cmd[:8], obs[:len(cmd)]]
    for field, value in (("vx", math.nan), ("omega", math.inf), ("v", 1e6), ("seq", 0)):
        c = make_command(M)
        setattr(c, field, value)
        hostile["velocity_cmd_t"].append(c.encode())
    hb = make_heartbeat(M).encode()
    hostile["heartbeat_t"] += [hb[:-3], hb + b"\0\0", cmd]
    for name in seeds:
        folder = CORPUS / name
        folder.mkdir(parents=True, exist_ok=True)
        for i, data in enumerate(seeds[name] + hostile[name]):
            (folder / f"seed-{i:02d}").write_bytes(data)
        print(name, len(seeds[name] + hostile[name]), "seeds")


if __name__ == "__main__":
    main()
