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


def test_rths_run_interrupted_keeps_the_recording_and_says_so(tmp_path):
    import signal
    import subprocess
    import sys
    import time
    from rths_nodes.summary import summarize
    out = tmp_path / 'stopped.mcap'
    proc = subprocess.Popen([sys.executable, '-m', 'rths_nodes.cli', 'run', '--duration', '600',
                             '--out', str(out)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while (not out.exists() or out.stat().st_size < 200_000) and time.monotonic() < deadline:
        time.sleep(0.2)
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130, stderr
    assert 'interrupted by SIGINT after' in stdout
    assert summarize(out).end_reason.startswith('interrupted by SIGINT')
