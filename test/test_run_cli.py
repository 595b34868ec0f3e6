"""`rths run` (the engine from the command line) and its refusals."""
from rths_nodes.cli import main


def test_rths_run_records_and_summarises(tmp_path, capsys):
    out = tmp_path / 'engine.mcap'
    assert main(['run', '--duration', '0.2', '--seed', '2', '--out', str(out)]) == 0
    text = capsys.readouterr().out
    assert 'steps:               100' in text and str(out) in text
    assert out.stat().st_size > 1000


def test_rths_run_refuses_a_bad_configuration(tmp_path, capsys):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('clock:\n  ros__parameters:\n    duration: -1.0\n')
    from rths_nodes.config import CONFIG_DIR
    assert main(['run', '--config', str(CONFIG_DIR / 'default.yaml'), '--config', str(bad),
                 '--out', str(tmp_path / 'x.mcap')]) == 2
    assert 'clock.duration = -1.0 must be > 0' in capsys.readouterr().err
    assert not (tmp_path / 'x.mcap').exists()


def test_rths_without_a_command_shows_help(capsys):
    assert main([]) == 2
    assert 'sysid' in capsys.readouterr().out


def test_rths_run_never_overwrites_without_force(tmp_path, capsys):
    out = tmp_path / 'old.mcap'
    out.write_bytes(b'keep me')
    assert main(['run', '--duration', '0.02', '--out', str(out)]) == 2
    assert 'exists; pass --force' in capsys.readouterr().err
    assert out.read_bytes() == b'keep me'
    assert main(['run', '--duration', '0.02', '--out', str(out), '--force']) == 0
    assert out.stat().st_size > 1000


def test_rths_run_names_a_bad_duration(capsys):
    assert main(['run', '--duration', '-5']) == 2
    err = capsys.readouterr().err
    assert '--duration must be > 0 s, got -5' in err and 'default.yaml' not in err


def test_rths_help_says_what_the_tool_does(capsys):
    assert main(['--help']) == 0
    text = capsys.readouterr().out
    assert 'wave energy converter' in text and 'scripts/rths_launch.sh' in text
