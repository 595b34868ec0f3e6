"""The predictor-corrector reproduces a polynomial of its own order exactly."""
import numpy as np
import pytest

from rths_nodes.predictor import PHASE_CORRECT, PHASE_PREDICT, PredictorCorrector


@pytest.mark.parametrize('order', [1, 2, 3])
@pytest.mark.parametrize('latency', [0, 2, 4])
def test_polynomial_of_its_own_order_is_reproduced(order, latency):
    n = 5
    coeffs = np.array([3.0, -1.5, 0.25, 0.125])[:order + 1]

    def p(s):   # s in units of the integration step
        return np.array([sum(c * s ** i for i, c in enumerate(coeffs)), 2.0, -1.0])

    # A history consistent with the polynomial (the initial target held would not be one).
    pc = PredictorCorrector(order, n, p(0.0), [p(float(m)) for m in range(-order, 1)])
    seen = set()
    for step in range(0, 12 * n):
        j, i = divmod(step, n)
        if i == latency:
            pc.add_target(j + 1, p(float(j + 1)))
        value, phase = pc.command(step)
        seen.add(phase)
        np.testing.assert_allclose(value, p(step / n), rtol=0, atol=1e-11)
    assert PHASE_CORRECT in seen and (latency == 0 or PHASE_PREDICT in seen)


def test_lower_order_cannot_follow_a_cubic():
    n = 5
    p = lambda s: np.array([s ** 3, 0.0, 0.0])   # noqa: E731
    pc = PredictorCorrector(1, n, p(0.0), [p(-1.0), p(0.0)])
    errors = []
    for step in range(5 * n):
        j, i = divmod(step, n)
        if i == 2:
            pc.add_target(j + 1, p(float(j + 1)))
        errors.append(abs(pc.command(step)[0][0] - p(step / n)[0]))
    assert max(errors) > 1e-3


def test_targets_must_arrive_in_order():
    pc = PredictorCorrector(2, 5, np.zeros(3))
    with pytest.raises(ValueError, match='expected 1'):
        pc.add_target(2, np.zeros(3))
