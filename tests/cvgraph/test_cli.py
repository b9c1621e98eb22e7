import subprocess
import sys

import yaml

from cvgraph.cli import main


def test_config_prints_the_resolved_yaml(capsys):
    assert main(["config", "--set", "filter.n_particles=1000"]) == 0
    out = yaml.safe_load(capsys.readouterr().out)
    assert out["filter"]["n_particles"] == 1000
    assert out["ppf"]["k"] == 20


def test_a_users_mistake_is_one_line_and_exit_2(capsys):
    assert main(["config", "--set", "ppf.kk=3"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "unknown key 'ppf.kk'" in err
    assert "Traceback" not in err


def test_python_dash_m_and_version():
    done = subprocess.run(
        [sys.executable, "-m", "cvgraph", "--version"], capture_output=True, text=True
    )
    assert done.returncode == 0 and done.stdout.startswith("cvgraph ")


def test_every_commands_help_renders(capsys):
    from cvgraph.cli import build_parser

    def commands(parser, path):
        yield path
        for action in parser._actions:
            if isinstance(getattr(action, "choices", None), dict):
                for name, sub in action.choices.items():
                    yield from commands(sub, [*path, name])

    paths = list(commands(build_parser(), []))
    assert ["recall"] in paths and ["dataset", "make"] in paths
    for path in paths:
        try:
            main([*path, "--help"])
        except SystemExit as stop:
            assert stop.code == 0, path
        assert "usage:" in capsys.readouterr().out, path
