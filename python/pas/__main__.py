"""``python -m pas`` (or ``pas``): the list of commands; ``python -m pas NAME ARGS...`` runs
``python -m pas.NAME ARGS...``."""

from __future__ import annotations

import runpy
import sys

from pas import __version__
from pas.resources import data_dir

# name -> what it does (one line each; the commands' own --help has the rest)
COMMANDS = {
    "evaluate": "a policy or an ORCA baseline on the test seeds, with the paper's metrics",
    "render": "GIF, MP4 and trajectory plot of one episode (one or several policies)",
    "scenario": "a look at a scenario (walls, starts, goals, people) before anything is played",
    "table": "result files side by side (markdown)",
    "pretrain": "GT-VAE pre-training",
    "train": "PaS-VAE or any learned method with recurrent PPO",
    "select": "re-validates a run's kept checkpoints, installs the best",
    "curves": "training curves of one or several runs",
    "report": "a run's summary page",
    "faults": "policies under detector faults (misses, false alarms, noise)",
    "generalize": "policies over crowd sizes, robot visibility and detector faults, paired tests",
    "collisions": "how a policy's collisions happen (bearing, approach, seen or not), beside a baseline",
    "sweep": "methods x seeds on Ray",
    "paper_table": "the paper's table from the table sweep",
    "export": "TorchScript policy for the robot, with metadata and sha256",
    "infer": "the inference process of the robot chain (LCM)",
    "replay": "a rosbag of the driver's inputs through the driver's code and the policy",
    "lcm_tools": "LCM hub, listener, lcm-spy with the pas types",
    "bench": "throughput of the core, of a PPO update and of training",
}


def usage() -> str:
    width = max(map(len, COMMANDS))
    lines = [f"pas {__version__}: crowd navigation with people as sensors",
             f"shipped presets, message definitions and policies: {data_dir()}", "",
             "usage: python -m pas COMMAND [ARGS...]   (the same as python -m pas.COMMAND)", ""]
    lines += [f"  {name:<{width}}  {what}" for name, what in COMMANDS.items()]
    lines += ["", "python -m pas COMMAND --help tells the rest."]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if not argv or argv[0] in ("-h", "--help", "help"):
        print(usage())
        return 0
    if argv[0] == "--version":
        print(__version__)
        return 0
    name = argv[0].replace("-", "_")
    if name not in COMMANDS:
        print(f"pas: no command {argv[0]!r}\n\n{usage()}", file=sys.stderr)
        return 2
    sys.argv = [f"python -m pas.{name}", *argv[1:]]
    runpy.run_module(f"pas.{name}", run_name="__main__", alter_sys=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
