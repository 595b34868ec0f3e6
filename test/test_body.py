"""Body proxy against analytic numbers; calm-water equilibrium of the whole loop."""
import math

import numpy as np
import pytest

from conftest import config_with
from rths_nodes.body import WecBody, hydrostatic_stiffness
from rths_nodes.engine import Engine

QUIET = {'sensor.position_noise': 0.0, 'sensor.angle_noise': 0.0,
         'sensor.velocity_noise': 0.0, 'sensor.angular_velocity_noise': 0.0}


def test_hydrostatics_against_capytaine(default_config):
    """Capytaine (WEC-Sim cylinder, CoG at the waterline) gives C33 = 3764.6 N/m and
    C55 = −632.7 N m/rad; our geometric formula with z_G = 0 must agree."""
    b = default_config.node('wec_body')
    c = hydrostatic_stiffness(1000.0, 9.81, b['radius'], b['draft'], b['displaced_volume'],
                              b['mass'], 0.0)
    assert c[2, 2] == pytest.approx(3764.6, rel=0.005)   # mesh polygon vs circle
    assert c[4, 4] == pytest.approx(-632.67, rel=0.01)


def test_free_heave_decay_period():
    cfg = config_with(wec_body={'waves.spectrum': 'calm', 'initial_heave': 0.01,
                                'heave_drag_coefficient': 0.0, **QUIET})
    body = WecBody.from_config(cfg)
    p = cfg.node('wec_body')
    wrench = body.static_line_wrench()
    heave = [body.step(0, None).position[2]]
    for k in range(1, 5000):
        heave.append(body.step(k, wrench).position[2])
    heave = np.array(heave)
    t = np.arange(len(heave)) * cfg.schedule().dt_con
    up = np.where((heave[:-1] < 0) & (heave[1:] >= 0))[0]
    crossings = t[up] - heave[up] * (t[up + 1] - t[up]) / (heave[up + 1] - heave[up])
    measured = np.mean(np.diff(crossings))
    a33 = np.array(p['added_mass']).reshape(6, 6)[2, 2]
    c33 = body.stiffness[2, 2]
    expected = 2 * math.pi * math.sqrt((p['mass'] + a33) / c33)
    assert measured == pytest.approx(expected, rel=0.02)
    assert np.abs(heave[-500:]).max() < 0.01   # it decays


def test_calm_water_loop_stays_at_the_pretensioned_equilibrium(tmp_path):
    cfg = config_with(clock={'duration': 4.0}, wec_body={'waves.spectrum': 'calm', **QUIET},
                      actuator={'load_cell_noise': 0.0})
    engine = Engine(cfg, tmp_path / 'calm.mcap', tmp_path)
    result = engine.run()
    assert result.end_reason == 'completed'
    assert np.abs(engine.body.x[:3]).max() < 1e-3   # within a millimetre
    assert np.abs(engine.body.v).max() < 1e-3


def test_same_seed_same_sea_different_seed_different_sea():
    a = WecBody.from_config(config_with(shared={'seed': 4}))
    b = WecBody.from_config(config_with(shared={'seed': 4}))
    c = WecBody.from_config(config_with(shared={'seed': 5}))
    t = 12.345
    assert a.excitation.elevation(t) == b.excitation.elevation(t)
    assert a.excitation.elevation(t) != c.excitation.elevation(t)


def test_irregular_sea_has_the_significant_height_asked(default_config):
    body = WecBody.from_config(default_config)
    hs = default_config.node('wec_body')['waves.significant_height']
    assert 4 * math.sqrt(np.sum(body.excitation.sea.amplitude ** 2) / 2) == \
        pytest.approx(hs, rel=0.02)


def test_block_wave_excitation_matches_the_direct_sum(default_config):
    """The body's blocks (rotation recurrence, re-anchored each block) against
    waves.WaveExcitation evaluated term by term at the same instants."""
    body = WecBody.from_config(default_config)
    dt = default_config.schedule().dt_con
    for step in (0, 1023, 1024, 2500, 20_000):
        row, force, eta, _ = body._wave(2 * step)
        direct = body.excitation.force(step * dt)
        scale = np.abs(direct).max() + 1e-9
        np.testing.assert_allclose(force[row], direct, rtol=0, atol=1e-11 * scale)
        assert eta[row] == pytest.approx(body.excitation.elevation(step * dt),
                                                          abs=1e-12)
