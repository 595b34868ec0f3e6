"""Froude similitude (DESIGN §3) and the three-loop schedule (Eq. 1)."""
import math

import numpy as np
import pytest

from rths_nodes.froude import QUANTITIES, FroudeScaling
from rths_nodes.timing import Schedule

LAM, RHO = 12.0, 1025.0 / 1000.0


@pytest.mark.parametrize('quantity, expected', [
    ('length', LAM), ('time', math.sqrt(LAM)), ('velocity', math.sqrt(LAM)),
    ('acceleration', 1.0), ('angle', 1.0), ('force', LAM ** 3 * RHO),
    ('moment', LAM ** 4 * RHO), ('mass', LAM ** 3 * RHO), ('stiffness', LAM ** 2 * RHO),
])
def test_factors_match_the_design_table(quantity, expected):
    assert FroudeScaling().factor(quantity) == pytest.approx(expected, rel=1e-15)


def test_factors_are_dimensionally_consistent():
    f = FroudeScaling()
    assert f.factor('velocity') == pytest.approx(f.factor('length') / f.factor('time'))
    assert f.factor('acceleration') == pytest.approx(f.factor('velocity') / f.factor('time'))
    assert f.factor('force') == pytest.approx(f.factor('mass') * f.factor('acceleration'))
    assert f.factor('moment') == pytest.approx(f.factor('force') * f.factor('length'))


@pytest.mark.parametrize('quantity', QUANTITIES)
def test_round_trips_are_exact_to_the_last_bit(quantity):
    rng = np.random.default_rng(7)
    values = rng.normal(0.0, 1e3, 10_000)
    f = FroudeScaling()
    back = f.to_lab(f.to_full(values, quantity), quantity)
    np.testing.assert_array_max_ulp(back, values, maxulp=1)
    again = f.to_full(f.to_lab(values, quantity), quantity)
    np.testing.assert_array_max_ulp(again, values, maxulp=1)


def test_bad_scale_and_quantity_are_refused():
    with pytest.raises(ValueError, match='scale'):
        FroudeScaling(scale=-1.0)
    with pytest.raises(ValueError, match='unknown Froude quantity'):
        FroudeScaling().factor('temperature')


def test_schedule_gives_the_papers_integration_step():
    s = Schedule()
    assert s.dt_con == 0.002 and s.dt_sim == pytest.approx(0.01)
    assert s.dt_int == pytest.approx(0.034641, abs=1e-6)   # Eq. 1, paper: 0.0346 s
    assert [s.is_exchange(k) for k in range(6)] == [True, False, False, False, False, True]
    assert s.answer_step(3) == 17 and s.is_answer(17)


def test_time_is_integer_nanoseconds_and_never_accumulates():
    s = Schedule()
    k = 123_456_789
    assert s.time_ns(k) == k * 2_000_000
    acc = 0.0
    for _ in range(10_000):
        acc += 0.002
    assert s.time_s(10_000) == 20.0 and acc != 20.0   # why steps are integers


def test_latency_must_not_be_negative():
    with pytest.raises(ValueError, match='host_latency_steps'):
        Schedule(host_latency_steps=-1)


@pytest.mark.parametrize('latency', [0, 2, 4, 5, 7, 12])
def test_each_answer_enters_latency_steps_after_its_exchange(latency):
    s = Schedule(exchange_every=5, host_latency_steps=latency)
    answers = [k for k in range(60) if s.is_answer(k)]
    assert answers == [5 * j + latency for j in range(len(answers))]
    assert [s.answered_exchange(k) for k in answers] == list(range(len(answers)))
