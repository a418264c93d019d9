"""The command line: bad values are argparse errors naming them, every option documented."""

import gymnasium as gym
import numpy as np
import pytest

from agents.cli import main


@pytest.mark.parametrize(
    "argv, message",
    [
        (["solve", "--grid", "10x10"], "expected NXxNYxNT"),
        (["solve", "--map", "atlantis"], "unknown map 'atlantis'"),
        (["solve", "--map", "missing.yaml"], "map file 'missing.yaml' not found"),
        (["solve", "--scenario", "atlantis"], "unknown map 'atlantis'"),
        (["solve", "--goal", "1,2"], "expected X,Y,THETA"),
        (["solve", "--car", "W=-1"], "W"),
        (["solve", "--car", "wheels=4"], "KEY=VALUE pairs among W, d, R"),
        (["solve-many", "--seeds", "5:2"], "expected START:STOP"),
        (["rollout", "--episodes", "0"], "a whole number >= 1"),
        (["rollout", "--env-kwargs", "[1]"], "a JSON object"),
    ],
)
def test_bad_values_are_usage_errors(argv, message, capsys):
    with pytest.raises(SystemExit) as exit_:
        main(argv)
    assert exit_.value.code == 2
    assert message in capsys.readouterr().err


def test_version_and_every_option_has_help_with_its_default(capsys):
    import argparse

    from agents.cli import build_parser

    with pytest.raises(SystemExit) as exit_:
        main(["--version"])
    assert exit_.value.code == 0 and capsys.readouterr().out.startswith("hjcar ")
    parser = build_parser()
    commands = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction)).choices
    for name, sub in commands.items():
        if name == "bench":
            continue  # its own parser, agents.benchmark
        assert sub.formatter_class is argparse.ArgumentDefaultsHelpFormatter, name  # shows each default
        for action in sub._actions:
            if isinstance(action, argparse._HelpAction) or action.help == argparse.SUPPRESS:
                continue
            assert action.help, (name, action.dest)
        assert "(default: free)" in " ".join(commands["solve"].format_help().split())


def test_solve_takes_a_map_file_goal_and_car(tmp_path, capsys):
    out = tmp_path / "vf.npz"
    assert main(["solve", "--map", "examples/warehouse.yaml", "--goal", "0.66,-0.62,1.5708", "--car", "W=4,d=0.07,R=0.04",
                 "--grid", "81x61x24", "--position-tol", "0.02", "--heading-tol", "0.1", "--quiet", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "map warehouse" in text and "grid 81x61x24" in text and out.is_file()


def test_rollout_of_the_goal_env_writes_flat_observations(tmp_path, capsys):
    out = tmp_path / "goal.npz"
    assert main(["rollout", "--env", "HJCarGoal-v0", "-n", "2", "--env-kwargs", '{"grid_shape": [41, 41, 24]}',
                 "--out", str(out), "--quiet"]) == 0
    from agents.rollouts import load_npz

    episodes = load_npz(out)
    space = gym.make("HJCarGoal-v0", grid_shape=(41, 41, 24)).observation_space
    first = gym.spaces.unflatten(space, episodes.observations[0])
    np.testing.assert_allclose(first["achieved_goal"][:2], episodes.states[0][:2])
    assert "2 expert episodes" in capsys.readouterr().out
