"""The MoorDyn tether against independent numbers: a hand solution and MoorPy."""
import math
import re
import shutil

import numpy as np
import pytest

from rths_nodes.config import CONFIG_DIR
from rths_nodes.moordyn_file import read_moordyn_input
from rths_nodes.mooring import Mooring, MooringError
from rths_nodes.rate_transition import FairleadSample
from rths_nodes.timing import Schedule

TETHER = CONFIG_DIR / 'tether.moordyn.txt'


def hand_pretension(path):
    """Vertical elastic line under its own wet weight w: the tension grows by w per metre
    from anchor to fairlead, and the stretch is ∫T/EA, so for anchor-fairlead distance D
    and unstretched length L: T_top = EA (D − L)/L + w L/2."""
    md = read_moordyn_input(path)
    line = md.lines[1]
    ea = md.line_types[line['type']]['EA']
    w = md.wet_weight(line['type'])
    a = np.array(md.points[line['a']]['position'])
    b = np.array(md.points[line['b']]['position'])
    d = float(np.linalg.norm(b - a))
    return ea * (d - line['length']) / line['length'] + w * line['length'] / 2.0


def start(tmp_path, path=TETHER):
    m = Mooring(path, Schedule(), workdir=tmp_path / 'moordyn')
    return m, m.start(FairleadSample(0, 0, np.zeros(3), np.zeros(3)))


def test_static_pretension_matches_the_hand_value(tmp_path):
    mooring, answer = start(tmp_path)
    mooring.close()
    hand = hand_pretension(TETHER)
    assert answer.force[2] < 0   # the line pulls the body down
    assert answer.tension == pytest.approx(hand, rel=0.01)
    assert abs(answer.force[0]) < 1e-6 * hand and abs(answer.force[1]) < 1e-6 * hand


def test_static_pretension_matches_moorpy(tmp_path):
    moorpy = pytest.importorskip('moorpy')
    system = moorpy.System(file=str(TETHER))
    system.initialize()
    system.solveEquilibrium()
    moorpy_tension = system.lineList[0].TB
    mooring, answer = start(tmp_path)
    mooring.close()
    assert answer.tension == pytest.approx(moorpy_tension, rel=0.02)


def test_stretching_the_line_raises_the_tension_by_its_axial_stiffness(tmp_path):
    mooring, answer = start(tmp_path)
    md = read_moordyn_input(TETHER)
    k_axial = md.line_types['tether']['EA'] / md.lines[1]['length']
    lift = 0.05   # [m, full scale], slowly
    forces = []
    for j in range(400):
        z = lift * min(1.0, j / 200)
        forces.append(mooring.step(FairleadSample(5 * j, j, np.array([0, 0, z]),
                                                  np.zeros(3))).tension)
    mooring.close()
    assert forces[-1] - answer.tension == pytest.approx(k_axial * lift, rel=0.03)


def test_instability_stops_with_moordyns_message(tmp_path):
    unstable = tmp_path / 'unstable.txt'
    text = re.sub(r'^\S+(\s+dtM)', r'0.5\1', TETHER.read_text(), flags=re.M)
    assert '0.5     dtM' in text
    unstable.write_text(text)
    mooring, _ = None, None
    with pytest.raises(MooringError) as info:
        mooring, _ = start(tmp_path, unstable)
        for j in range(200):
            mooring.step(FairleadSample(5 * j, j, np.array([0, 0, 2.0 * math.sin(j / 3)]),
                                        np.zeros(3)))
    assert 'MoorDyn' in str(info.value)


def test_a_missing_input_file_is_named(tmp_path):
    with pytest.raises(MooringError, match='nope.txt'):
        Mooring(tmp_path / 'nope.txt', Schedule())


def test_moordyn_never_writes_into_config(tmp_path):
    before = sorted(p.name for p in CONFIG_DIR.iterdir())
    mooring, _ = start(tmp_path)
    mooring.step(FairleadSample(0, 0, np.zeros(3), np.zeros(3)))
    mooring.close()
    assert sorted(p.name for p in CONFIG_DIR.iterdir()) == before
    assert any(p.suffix == '.out' for p in (tmp_path / 'moordyn').iterdir())


def test_a_working_directory_it_made_itself_is_removed_on_close():
    mooring = Mooring(TETHER, Schedule())
    mooring.start(FairleadSample(0, 0, np.zeros(3), np.zeros(3)))
    made = mooring.workdir
    assert (made / 'moordyn.log').exists()
    mooring.close()
    assert not made.exists()


def test_a_given_working_directory_is_kept(tmp_path):
    mooring, _ = start(tmp_path)
    mooring.close()
    assert (tmp_path / 'moordyn' / TETHER.name).exists()


def test_fairlead_is_the_same_point_at_both_scales(default_config):
    md = read_moordyn_input(TETHER)
    coupled = [p for p in md.points.values() if p['attachment'] == 'Coupled'][0]
    lab = np.array(default_config.sections['/**']['fairlead'])
    full = default_config.froude().to_full(lab, 'length')
    np.testing.assert_allclose(coupled['position'], full, atol=1e-4)


def test_pretension_balances_the_bodys_net_buoyancy(default_config, tmp_path):
    """Config consistency: MoorDyn's static tension, at lab scale, holds the body."""
    _, answer = start(tmp_path)
    body = default_config.node('wec_body')
    net = (body['rho_lab'] * body['displaced_volume'] - body['mass']) * body['gravity']
    assert default_config.froude().to_lab(answer.tension, 'force') == pytest.approx(net, rel=0.01)
    shutil.rmtree(tmp_path / 'moordyn', ignore_errors=True)
