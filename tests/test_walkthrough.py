"""The README's "Your first creature" runs as written: build, constrain by position, comb, grow,
preview and validate."""

import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

from test_cli import usdhair_command

ROOT = Path(__file__).resolve().parents[1]


def walkthrough():
    text = (ROOT / "README.md").read_text()
    section = re.search(r"## Your first creature\n(.*?)\n## ", text, re.S).group(1)
    python = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    shell = re.search(r"```sh\n(.*?)```", section, re.S).group(1)
    return python, [line for line in shell.splitlines() if line.strip()]


def test_your_first_creature_runs_as_written(tmp_path):
    python, commands = walkthrough()
    (tmp_path / "creature.py").write_text(python)
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    done = subprocess.run([sys.executable, "creature.py"], cwd=tmp_path, env=env, capture_output=True,
                          text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    outputs = []
    for command in commands:
        words = shlex.split(command)
        assert words[0] == "usdhair", command
        done = subprocess.run(usdhair_command() + words[1:], cwd=tmp_path, env=env, capture_output=True,
                              text=True, timeout=300)
        assert done.returncode == 0, (command, done.stderr)
        assert "warning" not in done.stderr + done.stdout, (command, done.stderr, done.stdout)
        outputs.append(done)
    assert "no problems" in outputs[-1].stderr
    for name in ("out/creature.hair.usdc", "out/creature.groomed.usda", "creature.png", "field.png"):
        assert (tmp_path / name).is_file(), name
    assert "20000 hairs" in outputs[0].stderr


def test_the_authoring_example_runs_on_the_walkthroughs_creature(tmp_path):
    python, _ = walkthrough()
    text = (ROOT / "README.md").read_text()
    section = re.search(r"## Authoring constraints from Python\n(.*?)\n## ", text, re.S).group(1)
    example = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    for name, code in (("creature.py", python), ("example.py", example)):
        (tmp_path / name).write_text(code)
        done = subprocess.run([sys.executable, name], cwd=tmp_path, env=env, capture_output=True, text=True,
                              timeout=300)
        assert done.returncode == 0, done.stderr
    done = subprocess.run(usdhair_command() + ["validate", "creature.usda"], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout
