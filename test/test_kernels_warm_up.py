"""rths_nodes.kernels: after a node's warm-up, stepping its core compiles nothing more, so an
empty numba cache costs start-up time and never step 0's `step_timeout`."""
import subprocess
import sys
import textwrap

import pytest

CHECK = textwrap.dedent("""
    import numba
    from rths_nodes import actuator, actuator_mechanisms, body, filters, motor_model, rigid_body
    from rths_nodes.config import load_config
    from rths_nodes.engine import Engine
    from rths_nodes.kernels import warm_up

    def signatures():
        found = {}
        for module in (actuator, actuator_mechanisms, body, filters, motor_model, rigid_body):
            for name, obj in vars(module).items():
                if isinstance(obj, numba.core.registry.CPUDispatcher):
                    found[f'{module.__name__}.{name}'] = list(obj.signatures)
        return found

    config = load_config(overrides={'clock': {'duration': 0.1}})
    warm_up(config, 'wec_body')
    warm_up(config, 'actuator')
    before = signatures()
    assert any(before.values()), 'the warm-up compiled nothing'
    Engine(config).run()
    after = signatures()
    new = {k: v[len(before[k]):] for k, v in after.items() if v != before[k]}
    print(repr(new))
""")


def test_a_run_after_the_warm_up_compiles_nothing_new():
    out = subprocess.run([sys.executable, '-c', CHECK], capture_output=True, text=True,
                         check=True, timeout=600)
    assert out.stdout.strip() == '{}', f'compiled during the run: {out.stdout}'


RATE_TRANSITION = textwrap.dedent("""
    import sys
    import numba
    import numpy as np
    from rths_nodes import predictor, rate_transition
    from rths_nodes.config import load_config
    from rths_nodes.kernels import warm_up
    from rths_nodes.rate_transition import MooringAnswer, RateTransition

    def signatures():
        return {f'{m.__name__}.{n}': list(o.signatures)
                for m in (predictor, rate_transition) for n, o in vars(m).items()
                if isinstance(o, numba.core.registry.CPUDispatcher)}

    lead = float(sys.argv[1])
    config = load_config(overrides={'rate_transition': {'motion_lead': lead}})
    warm_up(config, 'rate_transition')
    before = signatures()
    assert any(before.values()), 'the warm-up compiled nothing'
    core = RateTransition.from_config(config)       # driven as the node drives it
    every = core.schedule.exchange_every
    core.receive(MooringAnswer(0, 0, 0, np.array((0.0, 0.0, -9.0e5))))
    for k in range(4 * every):
        moved = (0.01 * k, 0.0, 0.002 * k)          # decoded messages carry tuples
        sample = core.fairlead_sample(k, moved, (0.01, 0.0, 0.002))
        if sample is not None:
            core.receive(MooringAnswer(k, sample.exchange, k + every,
                                       np.array((1.0e3 * k, 0.0, -9.0e5))))
        core.is_late(k)
        core.command(k)
    after = signatures()
    print(repr({k: v[len(before[k]):] for k, v in after.items() if v != before[k]}))
""")


@pytest.mark.parametrize('lead', [0.0, 0.01])
def test_the_rate_transition_compiles_nothing_at_step_0_after_its_warm_up(lead):
    """Its predictor (and, with a motion lead, led_motion) compiled inside step 0 on a fresh
    clone: beside four CPU-bound processes that took longer than the step timeout."""
    out = subprocess.run([sys.executable, '-c', RATE_TRANSITION, str(lead)],
                         capture_output=True, text=True, check=True, timeout=600)
    assert out.stdout.strip() == '{}', f'compiled during the run: {out.stdout}'
