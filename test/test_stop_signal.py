"""A stop signal (Ctrl-C, the launcher's SIGTERM) reaching a node process while it spins is a
request read by the spin loop, never an exception raised wherever the signal lands: raised
inside the recorder's MCAP writer it cut the writer between writing bytes and counting them,
and the file it then closed pointed its summary at the wrong offset (CI, stop 20)."""
import faulthandler
import os
import signal

import pytest
from mcap.reader import make_reader

from rths_nodes.nodes import common
from rths_nodes.recording.writer import RunWriter
from rths_nodes.topics import BODY_STATE


@pytest.fixture
def stop_handler(monkeypatch):
    """This process's SIGINT handled as a node's, with the grace-period exit disarmed."""
    monkeypatch.setattr(common, 'STOPPED_BY', [])
    monkeypatch.setattr(faulthandler, 'dump_traceback_later', lambda *args, **kwargs: None)
    previous = signal.signal(signal.SIGINT, common._stop_like_ctrl_c)
    yield
    signal.signal(signal.SIGINT, previous)


def test_while_spinning_a_stop_signal_lets_the_recording_close_whole(tmp_path, stop_handler,
                                                                     monkeypatch):
    monkeypatch.setattr(common, '_spinning', True)
    writer = RunWriter(tmp_path / 'stopped.mcap', chunk_size=4096)
    for step in range(3000):
        writer.write(BODY_STATE, step * 2_000_000, bytes(200))
        if step % 500 == 250:
            os.kill(os.getpid(), signal.SIGINT)      # handled at the next bytecode
    writer.close()
    assert common.STOPPED_BY == ['SIGINT'] * 6
    assert not common.running([])
    with open(tmp_path / 'stopped.mcap', 'rb') as stream:
        assert make_reader(stream).get_summary().statistics.message_count == 3000


def test_before_spinning_a_stop_signal_interrupts_at_once(stop_handler, monkeypatch):
    monkeypatch.setattr(common, '_spinning', False)
    with pytest.raises(KeyboardInterrupt):
        os.kill(os.getpid(), signal.SIGINT)
    assert common.STOPPED_BY == ['SIGINT']
