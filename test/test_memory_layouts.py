"""The memory model keeps the byte identity between layouts (issue 11, point 7): a 2 s run
with `radiation: state_space` in six processes and in the engine records the same bytes on
every data topic.  Each process fits the radiation state space itself; OpenBLAS held to one
thread during the fit (rths_nodes/hydro/blas.py) is what makes the realisations equal."""
from graph_tools import launch, payloads
from rths_nodes.config import CONFIG_DIR, load_config
from rths_nodes.engine import Engine


def test_state_space_run_is_byte_identical_in_six_processes_and_the_engine(tmp_path, ros_env):
    layer = tmp_path / 'memory.yaml'
    layer.write_text('wec_body:\n  ros__parameters:\n    radiation: state_space\n')
    files = [CONFIG_DIR / 'default.yaml', layer]
    graph = tmp_path / 'graph.mcap'
    ros_env['RTHS_SKIP_SETUP'] = '1'
    proc = launch(graph, ros_env, '--config', files[0], '--config', layer, '--duration', 2,
                  '--seed', 5)
    assert proc.returncode == 0, proc.stderr
    engine = tmp_path / 'engine.mcap'
    config = load_config(files, overrides={'clock': {'duration': 2.0}, '/**': {'seed': 5}})
    assert config.sections['wec_body']['radiation'] == 'state_space'
    Engine(config, engine, tmp_path).run()
    a, b = payloads(graph), payloads(engine)
    assert set(a) == set(b) and len(a['target/body_state']) == 1000
    for topic in a:
        assert a[topic] == b[topic], topic
