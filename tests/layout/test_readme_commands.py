"""Every command in the README works as written.

The fast test parses each `cpp-mujoco` command with the CLI's own parser, and resolves the config
of each `train` command. That catches a renamed flag, section or recipe. The slow one runs the
README's commands in order in a fresh clone of the repository, with this environment's install:
- a command must exit 0, or still be running without error after its time budget;
- a long one (a 100k-step training run, an evaluation of 100 episodes, a server) is then
  interrupted with Ctrl-C, as a user would;
- training writes a checkpoint on Ctrl-C, so the commands that follow (eval, table, a second
  curriculum stage) find the runs they name.
The two set-up commands at the top are CI's own job (`.ci/run` runs the second one); here only
their `cpp-mujoco` / `pytest` part is checked.
"""

from __future__ import annotations

import os
import re
import shlex
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
README = ROOT / "README.md"
BUDGET_S = 90          # per long-running command, before the Ctrl-C


def readme_commands() -> list[str]:
    """The shell commands of the README's bash blocks, in order, comments stripped."""
    commands = []
    for block in re.findall(r"```bash\n(.*?)```", README.read_text(), re.S):
        for line in block.splitlines():
            line = re.sub(r"\s+#.*$", "", line).strip()
            if line and not line.startswith("#"):
                commands.append(line)
    return commands


def project_commands() -> list[list[str]]:
    """Each `cpp-mujoco ...` invocation (the last part of a `&&` chain), as argv without the program."""
    out = []
    for command in readme_commands():
        last = command.split("&&")[-1].strip()
        argv = shlex.split(last)
        if argv and argv[0] == "cpp-mujoco":
            out.append(argv[1:])
    return out


def test_the_readme_has_its_two_commands_first():
    commands = readme_commands()
    assert commands[0].endswith("cpp-mujoco train") and "pip install" in commands[0]
    assert commands[1].endswith("python -m pytest") and '".[dev]"' in commands[1]
    assert Path(ROOT / ".ci" / "run").read_text().count(commands[1].split("&& ", 1)[1]) == 1, \
        ".ci/run must run the README's test command"


def test_every_project_command_parses_and_every_training_config_resolves():
    from cpp_mujoco.cli import build_parser, train_config_from_args

    commands = project_commands()
    assert len(commands) >= 10
    for argv in commands:
        args = build_parser().parse_args(argv)
        if argv[0] == "train":
            train_config_from_args(args)     # refuses a bad key, value, recipe or task


def _run(command: str, cwd: Path, env: dict) -> tuple[int | None, str]:
    """(exit code, or None if still running at the budget and then interrupted; output)."""
    proc = subprocess.Popen(command, shell=True, cwd=cwd, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, start_new_session=True)
    try:
        out, _ = proc.communicate(timeout=BUDGET_S)
        return proc.returncode, out
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGINT)
        try:
            out, _ = proc.communicate(timeout=120)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            out, _ = proc.communicate()
        return None, out


@pytest.mark.slow
def test_readme_commands_run_as_written_in_a_fresh_clone(tmp_path):
    clone = tmp_path / "clone"
    subprocess.run(["git", "clone", "-q", str(ROOT), str(clone)], check=True)
    bin_dir = Path(sys.executable).parent        # this environment's cpp-mujoco, python, tensorboard
    env = dict(os.environ, PATH=f"{bin_dir}{os.pathsep}{os.environ['PATH']}", MUJOCO_GL="egl",
               OMP_NUM_THREADS="1", PYTHONPATH=str(clone))
    failures = []
    for command in readme_commands()[2:]:     # the set-up commands are CI's job
        started = time.time()
        code, out = _run(command, clone, env)
        if code not in (None, 0) or "Traceback" in out or "error:" in out:
            failures.append(f"$ {command}\n(exit {code} after {time.time() - started:.0f} s)\n{out[-2000:]}")
    assert not failures, "\n\n".join(failures)
