"""rths_nodes.kernels: after a node's warm-up, stepping its core compiles nothing more, so an
empty numba cache costs start-up time and never step 0's `step_timeout`."""
import subprocess
import sys
import textwrap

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
