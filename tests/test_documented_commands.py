"""Every command of README.md and docs/index.md runs as written, from a folder outside the clone,
with the installed package (the pas that ``scripts/setup.sh`` installed into ``.venv``).

The commands are read from the documents' ``bash`` blocks (a line, comments dropped); ``PLAN``
says how each runs here: in order, in one scratch folder per document, at a small size (extra
arguments such as ``--episodes 4``, which only shrink the work), with ROS on a master of its own
on 127.0.0.1 and LCM on a free port. A documented command without a plan entry, or an entry
whose command left the documents, fails: the documents cannot drift from what runs.

Kinds of step:
- ``ci``: the two commands of "Two commands", which CI runs itself (``.ci/run``); checked to be
  what ``.ci/run`` calls.
- ``env``: ``source .venv/bin/activate`` and ``export ...``: applied to the environment of the
  steps after them (the export is evaluated by bash in the clone).
- ``clone``: a script of the clone, run in the clone.
- ``run``: run in the scratch folder; must exit 0.
- ``serve``: a long-running command (roslaunch), started in its own process group; must stay up
  until its output shows it is ready, runs the ``during`` steps meanwhile, then gets SIGINT.
- ``during``: runs while the named ``serve`` step is up (the README's "second terminal").
- ``help``: needs what this machine has not got (a display); its ``--help`` must work.

Every process is stopped by its process group in a ``finally`` block.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ("README.md", "docs/index.md")

# Shrinks a training to 2 updates of 8 envs x 32 steps, validating and keeping every update.
TINY_TRAIN = ("--total-steps 512 --set ppo.num_envs=8 ppo.num_steps=32 eval.val_episodes=4 "
              "eval.num_envs=4 train.val_interval=1 train.checkpoint_interval=1 train.keep_top=2 "
              "train.torch_threads=1")
TINY_PRETRAIN = ("--epochs 1 --set pretrain.train_episodes=2 pretrain.val_episodes=1 "
                 "pretrain.test_episodes=1 train.torch_threads=1")


@dataclass(frozen=True)
class Step:
    kind: str
    extra: str = ""           # appended arguments (small sizes, ports)
    ready: str = ""           # serve: regex of the output that says it is up
    during: str = ""          # during: the serve step's command
    expect: str = ""          # regex its output must contain
    timeout: float = 300.0


TB_LAUNCH_READY = r"process\[pas_driver-\d+\]: started"
PLAN = {
    # README, "Two commands"
    "bash scripts/setup.sh": Step("ci"),
    "bash scripts/test.sh": Step("ci"),
    "source .venv/bin/activate": Step("env"),
    # README, "On the robot"
    "bash scripts/build.sh": Step("clone", timeout=900),
    "export ROS_PACKAGE_PATH=$PWD/build/ros${ROS_PACKAGE_PATH:+:$ROS_PACKAGE_PATH}": Step("env"),
    "python -m pas.export --checkpoint docs/results/pas_vae_turtlebot --out turtlebot.ts":
        Step("run", "--parity-steps 4", expect=r"wrote turtlebot\.ts"),
    "roslaunch pas_ros turtlebot2i.launch model:=$PWD/turtlebot.ts":
        Step("serve", "lcm_port:={lcm_port}", ready=TB_LAUNCH_READY),
    "python -m pas.train --config configs/quick_fast.yaml --config configs/turtlebot.yaml "
    "--config configs/turtlebot_prior.yaml --out runs/turtlebot": Step("run", TINY_TRAIN),
    "python -m pas.select --run runs/turtlebot --threads 1": Step("run", "--episodes 4"),
    "python -m pas.export --checkpoint runs/turtlebot --out policy.ts":
        Step("run", "--parity-steps 4", expect=r"wrote policy\.ts"),
    "roslaunch pas_ros turtlebot2i.launch model:=$PWD/policy.ts":
        Step("serve", "lcm_port:={lcm_port}", ready=TB_LAUNCH_READY),
    "python -m pas.lcm_tools listen --quiet":
        Step("during", "--duration 3 --lcm-url tcpq://127.0.0.1:{lcm_port}",
             during="roslaunch pas_ros sim.launch", expect=r"PAS_OBSERVATION"),
    "python -m pas.lcm_tools spy": Step("help"),
    "rostopic echo -n 1 /pas_driver/grid/info":
        Step("during", during="roslaunch pas_ros sim.launch", expect=r"resolution", timeout=60),
    "python -m pas.export --checkpoint docs/results/pas_vae --out sim_policy.ts":
        Step("run", "--parity-steps 4", expect=r"wrote sim_policy\.ts"),
    "roslaunch pas_ros sim.launch model:=$PWD/sim_policy.ts kinematics:=holonomic":
        Step("serve", "lcm_port:={lcm_port}", ready=r"process\[pas_infer-\d+\]: started"),
    # docs/index.md, "Quick start"
    "python -m pas.evaluate --checkpoint docs/results/pas_vae --episodes 500 --out r.json":
        Step("run", "--episodes 4 --no-is"),
    "python -m pas.render --checkpoint docs/results/pas_vae --seed 1000 --out episode/":
        Step("run"),
    "python -m pas.pretrain --config configs/gt_vae_fast.yaml --out runs/gt_vae_fast":
        Step("run", TINY_PRETRAIN),
    "python -m pas.train --config configs/quick_fast.yaml --out runs/quick_fast":
        Step("run", TINY_TRAIN + " ppo.gt_vae=runs/gt_vae_fast/gt_vae.pt"),
    "python -m pas.evaluate --checkpoint runs/quick_fast --episodes 500 --out "
    "runs/quick_fast/test.json": Step("run", "--episodes 4 --no-is"),
}


def strip_comment(line: str) -> str:
    """The line without a trailing ``# comment`` (a ``#`` after a blank, outside quotes)."""
    quote = None
    for i, ch in enumerate(line):
        if quote:
            quote = None if ch == quote else quote
        elif ch in "'\"":
            quote = ch
        elif ch == "#" and (i == 0 or line[i - 1].isspace()):
            return line[:i].rstrip()
    return line.rstrip()


def documented_commands(text: str) -> list[str]:
    """The commands of the ``bash`` blocks of a markdown text, in order: one per line, lines
    ending in a backslash joined to the next, comments and blank lines dropped."""
    out, block, pending = [], False, ""
    for line in text.splitlines():
        if line.startswith("```"):
            block = line.strip() == "```bash"
            continue
        if not block:
            continue
        line = pending + strip_comment(line).strip()
        if line.endswith("\\"):
            pending = line[:-1].rstrip() + " "
            continue
        pending = ""
        if line:
            out.append(re.sub(r"\s+", " ", line))
    return out


def all_documented() -> dict[str, list[str]]:
    return {doc: documented_commands((ROOT / doc).read_text(encoding="utf-8")) for doc in DOCS}


# ---- the documents and the plan agree (no ROS, no install needed) -------------------------------


def test_extraction_joins_continuations_and_drops_comments():
    text = "x\n```bash\na --b \\\n    c  # why\n# only a comment\n\n'#' d # e\n```\n```\nno\n```\n"
    assert documented_commands(text) == ["a --b c", "'#' d"]


def test_every_documented_command_has_a_plan_and_every_plan_a_command():
    documented = {c for cmds in all_documented().values() for c in cmds}
    missing = sorted(documented - PLAN.keys())
    assert not missing, ("documented commands without an entry in PLAN (say how they run at a "
                         "small size): " + "; ".join(missing))
    stale = sorted(PLAN.keys() - documented)
    assert not stale, "PLAN entries no document has any more: " + "; ".join(stale)


def test_ci_runs_the_two_commands():
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8")
    for cmd, step in PLAN.items():
        if step.kind == "ci":
            assert re.search(rf"^{re.escape(cmd)}$", ci, re.M), f".ci/run does not run {cmd}"
            assert (ROOT / cmd.split()[-1]).is_file()


def test_every_python_m_pas_module_the_readme_names_exists():
    names = set(re.findall(r"python -m (pas\.\w+)", (ROOT / "README.md").read_text()))
    pkg = ROOT / "python" / "pas"
    missing = [n for n in sorted(names) if not (pkg / f"{n.split('.')[1]}.py").is_file()
               and not (pkg / n.split(".")[1] / "__main__.py").is_file()]
    assert not missing, missing


# ---- running them -------------------------------------------------------------------------------


def _installed_pas() -> Path | None:
    """The pas package this interpreter finds outside the working tree, or None."""
    code = "import pas, pathlib; print(pathlib.Path(pas.__file__).parent)"
    r = subprocess.run([sys.executable, "-c", code], cwd="/", capture_output=True, text=True,
                       env=_base_env(), timeout=60)
    return Path(r.stdout.strip()) if r.returncode == 0 else None


def _base_env() -> dict:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PAS_DATA_DIR")}
    env["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{env.get('PATH', '')}"
    return env


def _stale_files(installed: Path) -> list[str]:
    """Python files of the working tree that the installed copy lacks or has otherwise."""
    src = ROOT / "python" / "pas"
    return [str(p.relative_to(src)) for p in sorted(src.rglob("*.py"))
            if "__pycache__" not in p.parts and (not (installed / p.relative_to(src)).is_file()
                                                 or (installed / p.relative_to(src)).read_bytes()
                                                 != p.read_bytes())]


@pytest.fixture(scope="module")
def installed():
    where = _installed_pas()
    if where is None or where.resolve().is_relative_to((ROOT / "python").resolve()):
        pytest.skip("pas is not installed in this environment (bash scripts/setup.sh installs "
                    "it into .venv)")
    stale = _stale_files(where)
    assert not stale, (f"the installed pas ({where}) is not this working tree's ({len(stale)} "
                       f"files differ, e.g. {stale[:3]}): pip install --no-build-isolation .")
    return where


def _ros_ready() -> bool:
    from ros_build import ros_package_dir

    return (shutil.which("roslaunch") is not None and ros_package_dir() is not None
            and (ROOT / "build" / "ros" / "pas_ros" / "launch").exists())


class Runner:
    """Runs PLAN's steps of one document in a scratch folder, in order."""

    def __init__(self, scratch: Path):
        from pas.deploy.lcm_tools import free_port

        self.scratch = scratch
        self.env = _base_env()
        self.env.update(ROS_MASTER_URI=f"http://127.0.0.1:{free_port()}", ROS_IP="127.0.0.1",
                        ROS_HOSTNAME="127.0.0.1", ROS_HOME=str(scratch / ".ros"),
                        PYTHONUNBUFFERED="1", MPLBACKEND="Agg")
        self.ports = {"lcm_port": free_port()}
        self.log: list[str] = []
        self.ran: set[str] = set()

    def _cmd(self, cmd: str, step: Step) -> str:
        extra = step.extra.format(**self.ports)
        return f"{cmd} {extra}".strip()

    def run(self, cmd: str, step: Step, cwd: Path) -> str:
        full = self._cmd(cmd, step)
        t0 = time.monotonic()
        r = subprocess.run(["bash", "-c", full], cwd=cwd, env=self.env, capture_output=True,
                           text=True, timeout=step.timeout)
        out = r.stdout + r.stderr
        self.log.append(f"{full}: exit {r.returncode} in {time.monotonic() - t0:.1f} s")
        assert r.returncode == 0, f"`{full}` (in {cwd}) exited {r.returncode}:\n{out[-3000:]}"
        self.ran.add(cmd)
        if step.expect:
            assert re.search(step.expect, out), f"`{full}`: no {step.expect!r} in:\n{out[-2000:]}"
        return out

    def apply_env(self, cmd: str) -> None:
        if cmd.startswith("source "):
            activate = ROOT / cmd.split()[1]
            assert activate.is_file(), f"{activate} missing"
            assert Path(sys.executable).resolve().parent == (activate.parent).resolve() or \
                Path(sys.prefix).resolve() == activate.parent.parent.resolve(), \
                f"the tests do not run in {activate.parent.parent}"
            return
        name = cmd.split()[1].split("=")[0]
        r = subprocess.run(["bash", "-c", f"{cmd} && printf %s \"${name}\""], cwd=ROOT,
                           env=self.env, capture_output=True, text=True, timeout=30)
        assert r.returncode == 0, r.stderr
        self.env[name] = r.stdout

    def serve(self, cmd: str, step: Step, during: list[tuple[str, Step]]) -> None:
        from test_ros_chain import _stop_group  # SIGINT to the process group, then SIGKILL

        full = self._cmd(cmd, step)
        logf = self.scratch / f"serve_{len(self.log)}.log"
        proc = subprocess.Popen(["bash", "-c", f"exec {full}"], cwd=self.scratch, env=self.env,
                                stdout=open(logf, "w"), stderr=subprocess.STDOUT,
                                start_new_session=True)
        try:
            end = time.monotonic() + 90
            while not re.search(step.ready, logf.read_text(errors="replace")):
                assert proc.poll() is None, f"`{full}` exited {proc.returncode}:\n" + \
                    logf.read_text(errors="replace")[-3000:]
                assert time.monotonic() < end, f"`{full}` not ready in 90 s:\n" + \
                    logf.read_text(errors="replace")[-3000:]
                time.sleep(0.5)
            for dcmd, dstep in during:
                self.run(dcmd, dstep, self.scratch)
            time.sleep(2.0)
            text = logf.read_text(errors="replace")
            assert proc.poll() is None, f"`{full}` exited {proc.returncode}:\n{text[-3000:]}"
            assert "cannot launch node" not in text and "Traceback" not in text, text[-3000:]
            self.log.append(f"{full}: up, then stopped")
        finally:
            _stop_group(proc)


def _run_document(doc: str, tmp_path: Path) -> list[str]:
    commands = all_documented()[doc]
    runner = Runner(tmp_path)
    deferred: dict[str, list[tuple[str, Step]]] = {}
    for cmd in commands:
        step = PLAN[cmd]
        if step.kind == "during":
            deferred.setdefault(step.during, []).append((cmd, step))
    for cmd in commands:
        step = PLAN[cmd]
        if step.kind in ("ci", "during"):
            continue
        if step.kind == "env":
            runner.apply_env(cmd)
        elif step.kind == "clone":
            runner.run(cmd, step, ROOT)
        elif step.kind == "run":
            runner.run(cmd, step, tmp_path)
        elif step.kind == "help":
            runner.run(f"{cmd} --help", Step("run"), tmp_path)
        elif step.kind == "serve":
            runner.serve(cmd, step, [d for key, ds in deferred.items() if cmd.startswith(key)
                                     for d in ds])
    never = [c for ds in deferred.values() for c, _ in ds if c not in runner.ran]
    assert not never, f"no serve step for: {never}"
    return runner.log


@pytest.mark.ros
@pytest.mark.parametrize("doc", DOCS)
def test_documented_commands_run_from_another_folder(doc, installed, tmp_path):
    if any(PLAN[c].kind in ("serve", "during") for c in all_documented()[doc]) and \
            not _ros_ready():
        pytest.skip("needs roslaunch and the CMake build of package pas_ros (bash "
                    "scripts/build.sh)")
    scratch = tmp_path / "elsewhere"
    scratch.mkdir()
    log = _run_document(doc, scratch)
    print("\n".join(log))
    assert not (scratch / "configs").exists() and not (scratch / "docs").exists()
