"""The README's Python example runs and does what the text says."""

import re
from pathlib import Path

import numpy as np
import pytest

README = Path(__file__).resolve().parent.parent / "README.md"


@pytest.mark.slow
def test_readme_pipeline_example_runs():
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)
    assert blocks, "README has no python example"
    namespace: dict = {}
    exec(compile(blocks[0], "README.md", "exec"), namespace)
    traj, law = namespace["traj"], namespace["law"]
    assert traj.x.shape[0] == 12 and np.all(np.isfinite(traj.x))
    assert law.K.shape == (1, 4)
    # the vehicle holds its depth within half a metre in that sea
    assert np.max(np.abs(traj.x_dev[traj.state_names.index("z_d")])) < 0.5


def test_readme_names_every_cli_command():
    from auv_symbolic.cli import build_parser

    text = README.read_text()
    commands = build_parser()._subparsers._group_actions[0].choices
    for name in commands:
        assert f"auv-symbolic {name}" in text, name


@pytest.mark.slow
def test_readme_commands_example_runs():
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)
    namespace: dict = {}
    commands = next(b for b in blocks if "reference=" in b)
    for block in (blocks[0], commands):  # the commands example continues the pipeline's
        exec(compile(block, "README.md", "exec"), namespace)
    dive, step = namespace["dive"], namespace["step"]
    assert dive.x_dev[dive.state_names.index("z_d"), -1] == pytest.approx(5.0, abs=0.01)
    assert step.u_dev[step.input_names.index("delta_s"), -1] != 0.0
