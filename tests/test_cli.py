"""The command lines' one argument style (key=value, --help lists the keys) and its errors."""

import importlib
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

from tactiskill import cli

ROOT = Path(__file__).resolve().parents[1]


@dataclass
class Args:
    root: Path = cli.arg("a folder")
    n: int = cli.arg("a count", 3)
    scale: float | None = cli.arg("a scale", None)
    at: list[float] | None = cli.arg("instants", None)
    flag: bool = cli.arg("a switch", False)


def test_values_are_parsed_by_the_field_types():
    a = cli.parse_args(Args, ["root=/tmp/x", "n=5", "scale=0.5", "at=[1,2.5]", "flag=true"])
    assert a == Args(Path("/tmp/x"), 5, 0.5, [1.0, 2.5], True)
    a = cli.parse_args(Args, ["root=r", "scale=null", "at=3,4"])
    assert a.scale is None and a.at == [3.0, 4.0] and a.n == 3 and a.flag is False


def test_a_quoted_list_item_keeps_its_commas():
    """A sweep's run directories are named reward=full,robot=inspire,seed=0: quoted, one item each."""

    @dataclass
    class Runs:
        runs: list[Path] = cli.arg("run directories")

    a = cli.parse_args(Runs, ["runs=['s/reward=full,robot=inspire,seed=0', \"s/b,c\" ,d]"])
    assert a.runs == [Path("s/reward=full,robot=inspire,seed=0"), Path("s/b,c"), Path("d")]
    with pytest.raises(cli.UsageError, match="runs=.*unclosed '"):
        cli.parse_args(Runs, ["runs=['a,b"])


@pytest.mark.parametrize("argv,message", [
    (["n=5"], "missing root="),
    (["root=r", "bogus=1"], "unknown key 'bogus'; known: root, n, scale, at, flag"),
    (["root=r", "n=five"], "n=five: expected int"),
    (["root=r", "flag=maybe"], "flag=maybe: expected true or false"),
    (["root"], "arguments are key=value"),
])
def test_bad_arguments_name_the_key(argv, message):
    with pytest.raises(cli.UsageError, match=message.replace("[", r"\[")):
        cli.parse_args(Args, argv, "tool")


def test_run_dispatches_commands_and_prints_usage(capsys):
    seen = []
    cmds = {"go": (Args, lambda a: seen.append(a) or 0, "do it")}
    assert cli.run("tool", "A tool.", cmds, ["go", "root=r"]) == 0 and seen[0].root == Path("r")
    assert cli.run("tool", "A tool.", cmds, ["stop"]) == 2
    assert "give a command: go" in capsys.readouterr().err
    assert cli.run("tool", "A tool.", cmds, ["go", "n=1"]) == 2
    assert "missing root=" in capsys.readouterr().err
    assert cli.run("tool", "A tool.", cmds, ["--help"]) == 0
    out = capsys.readouterr().out
    assert "go: do it" in out and "root=<Path>  a folder (required)" in out and "n=<int>  a count (default 3)" in out


@pytest.mark.parametrize("module,keys", [
    ("tactiskill.data", ["generate:", "root=<Path>", "num_sequences=<int>"]),
    ("tactiskill.evaluate", ["run=<Path | null>", "splits=<list[str] | null>"]),
    ("tactiskill.report", ["runs=<list[Path] | null>", "split=<str>"]),
    ("tactiskill.archive", ["src=<Path>", "dst=<Path>", "skip=<list[Path] | null>"]),
    ("tactiskill.search", ["storage=<str>", "study=<str>"]),
    ("tactiskill.deploy", ["export:", "play:", "max_step=<int>"]),
])
def test_every_entry_point_lists_its_keys(module, keys, capsys):
    package = module in ("tactiskill.data", "tactiskill.deploy")  # python -m runs their __main__
    main = importlib.import_module(f"{module}.__main__" if package else module).main
    assert main(["--help"]) == 0
    out = capsys.readouterr().out
    for k in keys:
        assert k in out, (module, k)


def test_the_hydra_entry_point_is_named_tactiskill():
    proc = subprocess.run([sys.executable, "-m", "tactiskill", "--help"], cwd=ROOT, capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert "tactiskill is powered by Hydra" in proc.stdout and "reward: full, imitation" in proc.stdout


def test_bash_completion_completes_the_python_m_form_and_leaves_other_python_commands():
    """The installed completion, sourced in bash: ``python -m tactiskill reward=no`` offers the reward
    group's choices starting with ``no``; ``python train.py ...`` gets nothing from it."""
    import os
    import shutil

    bash = shutil.which("bash")
    if bash is None:
        pytest.skip("no bash on this machine")
    script = f"""
eval "$({sys.executable} -m tactiskill -sc install=bash)"
complete_line() {{
    COMP_LINE="$*"; COMP_POINT=${{#COMP_LINE}}; COMP_WORDS=($COMP_LINE); COMP_CWORD=$((${{#COMP_WORDS[@]}} - 1))
    COMPREPLY=(); _tactiskill_completion; echo "${{COMPREPLY[*]}}"
}}
complete_line {sys.executable} -m tactiskill reward=no
complete_line {sys.executable} train.py reward=no
"""
    out = subprocess.run([bash, "-c", script], capture_output=True, text=True, timeout=120, cwd=ROOT,
                         env={**os.environ, "PATH": f"{Path(sys.executable).parent}:{os.environ['PATH']}"})
    assert out.returncode == 0, out.stderr
    module, other = out.stdout.splitlines()[-2:]
    assert set(module.split()) == {"reward=no_align", "reward=no_bonus", "reward=no_safety"}
    assert other == ""
