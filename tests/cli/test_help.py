"""`lyapgen --help`: every command and every argument is described; `lyapgen methods`."""
import argparse

import pytest

from lyapgen import cli
from lyapgen.plant.methods import METHODS


def _subparsers():
    p = cli._parser()
    action = next(a for a in p._actions if isinstance(a, argparse._SubParsersAction))
    helps = {c.dest: c.help for c in action._choices_actions}
    return p, action.choices, helps


def test_every_command_and_argument_has_a_description():
    p, commands, helps = _subparsers()
    assert {"design", "verify", "simulate", "methods"} <= set(commands)
    missing = [a.dest for a in p._actions if not a.help]
    for name, sp in commands.items():
        if not helps.get(name):
            missing.append(name)
        missing += [f"{name} {a.dest}" for a in sp._actions
                    if not isinstance(a, argparse._HelpAction) and not a.help]
    assert not missing, f"arguments without a help text: {missing}"


@pytest.mark.parametrize("command", ["design", "verify", "simulate", "methods"])
def test_subcommand_help_prints(command, capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main([command, "--help"])
    assert exc.value.code == 0
    assert "usage: lyapgen " + command in capsys.readouterr().out


def test_methods_lists_the_method_table(capsys):
    assert cli.main(["methods"]) == 0
    out = capsys.readouterr().out
    for m in METHODS.values():
        assert f"\n{m.name}  (" in "\n" + out
        assert m.plant_class, f"{m.name} has no plant class in the method table"
    block = out.split("\nmrac  (")[1].split("\n", 4)
    assert any("reference_model" in line for line in block)
    assert "gains:  Kp, Kd" in out.split("robot_pd  (")[1]
