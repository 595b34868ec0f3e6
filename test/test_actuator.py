"""Motor/cable proxy (Eq. 3) and the actuator's interlocks."""
import numpy as np
import pytest

from conftest import config_with
from rths_nodes.actuator import Actuator
from rths_nodes.motor_model import MotorCableParams, simulate_force

ZERO3 = np.zeros(3)


@pytest.mark.parametrize('torque', [10.0, 26.0, 30.0])
def test_constant_torque_settles_where_eq3_says(torque):
    """At rest Eq. 3 gives τ = r·k_cable·(r θ) + r·k_motor·θ, f_out = k_cable·r·θ, so
    f_out = τ / (r + k_motor / k_cable).  Without dry friction the rest point is unique."""
    p = MotorCableParams(coulomb_friction=0.0)
    f, theta, theta_dot = simulate_force(p, np.full(4000, torque), 1e-3, f_initial=100.0)
    expected = torque / (p.pulley_radius + p.motor_stiffness / p.cable_stiffness)
    assert f[-1] == pytest.approx(expected, rel=1e-3)
    assert abs(theta_dot[-1]) < 1e-6


def test_dry_friction_stops_the_motor_inside_its_band():
    p = MotorCableParams()
    f, _, theta_dot = simulate_force(p, np.full(4000, 26.0), 1e-3, f_initial=150.0)
    exact = 26.0 / (p.pulley_radius + p.motor_stiffness / p.cable_stiffness)
    band = p.coulomb_friction / p.pulley_radius
    assert theta_dot[-1] == 0.0                    # stuck, not creeping
    assert abs(f[-1] - exact) <= band * 1.0001
    assert abs(f[-1] - exact) > 1e-3 * exact       # friction really acts


def actuator(**params):
    cfg = config_with(actuator=params) if params else config_with()
    return Actuator.from_config(cfg), cfg


def run_constant(act, f_cmd, steps, z=0.0):
    out = None
    for k in range(steps):
        out = act.step(k, f_cmd, np.array([0, 0, z]), ZERO3, ZERO3, ZERO3)
        if out.safe_stop:
            break
    return out


def test_controller_tracks_a_constant_command():
    act, _ = actuator(load_cell_noise=0.0)
    out = run_constant(act, 230.0, 500)
    assert out.safe_stop == ''
    assert out.f_out == pytest.approx(230.0, abs=0.05)
    np.testing.assert_allclose(out.wrench[:3], [0, 0, -out.f_out], atol=0.1)


def test_command_above_the_load_cell_rating_trips_a_safe_stop():
    act, cfg = actuator()
    rating = cfg.node('actuator')['limits.load_cell_rating']
    out = act.step(0, rating + 1.0, ZERO3, ZERO3, ZERO3, ZERO3)
    assert 'load cell rating' in out.safe_stop


def test_torque_never_exceeds_the_motor_limit():
    act, _ = actuator(**{'limits.torque_limit': 20.0})
    out = act.step(0, 230.0, ZERO3, ZERO3, ZERO3, ZERO3)   # needs 26 N m
    assert 'torque command' in out.safe_stop
    assert abs(out.tau_in) <= 20.0


def test_persistent_tracking_error_trips_a_safe_stop():
    act, cfg = actuator(**{'limits.tracking_error': 5.0, 'limits.tracking_error_steps': 10})
    run_constant(act, 230.0, 50)
    # the fairlead starts rising at 5 cm/s and the motion tracking does not see it
    out = None
    rise = np.array([0.0, 0.0, 0.05])
    for k in range(50, 200):
        z = rise * (k - 50) * 0.002
        out = act.step(k, 230.0, z, rise, ZERO3, ZERO3)
        if out.safe_stop:
            break
    assert 'tracking error' in out.safe_stop


def test_a_safe_stop_ends_the_run_and_is_recorded(tmp_path):
    from rclpy.serialization import deserialize_message
    from rths_interfaces.msg import RunEvent

    from rths_nodes.engine import Engine
    from rths_nodes.recording.reader import read_messages
    cfg = config_with(clock={'duration': 10.0}, actuator={'limits.load_cell_rating': 235.0})
    result = Engine(cfg, tmp_path / 'stop.mcap', tmp_path).run()
    assert result.end_reason.startswith('safe_stop') and result.steps < 5000
    events = [deserialize_message(p, RunEvent)
              for _, _, p in read_messages(tmp_path / 'stop.mcap', ['rths/event'])]
    stops = [e for e in events if e.kind == 'safe_stop']
    assert stops and 'load cell rating' in stops[0].reason and stops[0].step == result.steps - 1


def test_identified_mechanisms_are_accepted_and_simulated(tmp_path):
    """A model YAML from `rths diagnose` (motor + mechanisms) layers over the run config;
    a load-cell offset f0 makes the controller hold the *reading* at the command, so the
    true line force on the body is the command minus f0."""
    from rths_nodes.config import CONFIG_DIR, load_config
    model = tmp_path / 'improved.yaml'
    model.write_text((CONFIG_DIR / 'actuator.yaml').read_text() + (
        '    mechanisms:\n      offset: {f0: 5.0}\n      cable_damping: {coefficient: 800.0}\n'))
    config = load_config([CONFIG_DIR / 'default.yaml', model],
                         overrides={'actuator': {'load_cell_noise': 0.0}})
    act = Actuator.from_config(config)
    out = run_constant(act, 230.0, 1000)
    assert out.f_out == pytest.approx(230.0, abs=0.05)
    assert -out.wrench[2] == pytest.approx(225.0, abs=0.05)


@pytest.mark.parametrize('key, value, message', [
    ('mechanisms.friction.level', 1.0, 'unknown key actuator.mechanisms.friction.level'),
    ('mechanisms.slack.delta', 1.0, 'unknown key actuator.mechanisms.slack.delta'),
    ('mechanisms.cable_damping.coefficient', -3.0, 'not physical'),
])
def test_bad_mechanisms_are_refused(key, value, message):
    from rths_nodes.config import ConfigError
    with pytest.raises(ConfigError, match=message):
        config_with(actuator={key: value})


def test_no_mechanisms_is_exactly_eq3():
    """The augmented plant with nothing added is the nominal plant, bit for bit."""
    from rths_nodes.actuator_mechanisms import (augmented_substep, mechanism_vector,
                                                plant_tables)
    from rths_nodes.motor_model import substep, zoh_matrices
    p = MotorCableParams().as_array()
    m = mechanism_vector({})
    tables = plant_tables(p, m, 4e-4)
    pg = zoh_matrices(p, 4e-4)
    a = b = (0.006, 0.0)
    for i in range(2000):
        tau = 26.0 + 2.0 * np.sin(i / 50)
        a = substep(a[0], a[1], tau, 0.0, p, pg)
        b = augmented_substep(b[0], b[1], 0.0, tau, 0.0, 0.0, p, m, *tables)[:2]
        assert a == b
