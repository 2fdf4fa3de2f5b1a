"""Plugins: a user's package registers a component without editing src/; the Registry type."""
from __future__ import annotations

import os
import sys
import textwrap

import pytest
import torch
import yaml

from decomarl.registry import Registry, RegistryError, learners, load_components, mixers

from conftest import assert_completed, run_main, sacred_run_dirs

PLUGIN_SRC = textwrap.dedent('''
    """A user's own learner, registered from outside src/."""
    import os

    from decomarl.learners.q_learner import QLearner
    from decomarl.registry import learners


    @learners.register("counting_q_learner")
    class CountingQLearner(QLearner):
        """QLearner that counts its train() calls into $COUNT_FILE."""

        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            self.calls = 0

        def train(self, batch, t_env):
            self.calls += 1
            with open(os.environ["COUNT_FILE"], "w") as f:
                f.write(str(self.calls))
            return super().train(batch, t_env)
''')


def _write_plugin(root) -> None:
    pkg = root / "my_plugin"
    pkg.mkdir()
    (pkg / "__init__.py").write_text(PLUGIN_SRC)


def _write_alg(path, plugins: list[str] | None) -> None:
    """A user's alg YAML: QMIX's settings (``extends: qmix``) with the plugin's learner."""
    alg = {"extends": "qmix", "learner": "counting_q_learner"}
    if plugins is not None:
        alg["plugins"] = plugins
    path.write_text(yaml.safe_dump(alg))


RUN_ARGS = ["t_max=500", "env_args.n_pistons=3", "batch_size=2", "test_nepisode=2", "test_interval=500",
            "log_interval=250", "use_tensorboard=False", "use_tqdm=False", "seed=1"]


def test_plugin_learner_is_used(tmp_path):
    plugin_root = tmp_path / "plugins"
    plugin_root.mkdir()
    _write_plugin(plugin_root)
    alg_file = tmp_path / "counting_qmix.yaml"
    _write_alg(alg_file, ["my_plugin"])
    count_file = tmp_path / "count.txt"
    results = tmp_path / "res"
    env = {"PYTHONPATH": os.pathsep.join([str(plugin_root), os.environ.get("PYTHONPATH", "")]),
           "COUNT_FILE": str(count_file)}
    proc = run_main([f"--config={alg_file}", "--env-config=pistonball", "with", f"local_results_path={results}",
                     *RUN_ARGS], cwd=str(tmp_path), env=env)
    runs = sacred_run_dirs(str(results))
    assert len(runs) == 1, proc.stderr[-3000:]
    run_dir = runs[0]
    assert_completed(proc, run_dir)
    # the run dir is named after the alg file's stem
    assert os.path.basename(os.path.dirname(run_dir)) == "counting_qmix"

    calls = int(count_file.read_text())
    assert calls > 0
    # the final checkpoint's update count is the plugin learner's own count
    models = os.path.join(run_dir, "models")
    last = max(int(d) for d in os.listdir(models))
    assert last >= 500
    ckpt = torch.load(os.path.join(models, str(last), "checkpoint.pt"), weights_only=True)
    assert ckpt["n_updates"] == calls
    assert ckpt["learner"]["n_updates"] == calls


def test_plugin_learner_unknown_without_plugins_key(tmp_path):
    """Negative control: the same alg file without ``plugins`` must not find the learner."""
    plugin_root = tmp_path / "plugins"
    plugin_root.mkdir()
    _write_plugin(plugin_root)
    alg_file = tmp_path / "counting_qmix.yaml"
    _write_alg(alg_file, None)
    results = tmp_path / "res"
    env = {"PYTHONPATH": os.pathsep.join([str(plugin_root), os.environ.get("PYTHONPATH", "")]),
           "COUNT_FILE": str(tmp_path / "count.txt")}
    proc = run_main([f"--config={alg_file}", "--env-config=pistonball", "with", f"local_results_path={results}",
                     *RUN_ARGS], cwd=str(tmp_path), env=env)
    assert proc.returncode == 2
    line = proc.stderr.strip().splitlines()[-1]
    assert "counting_q_learner" in line and "q_learner" in line.split("available:")[-1]
    assert not results.exists()


@pytest.mark.parametrize("as_list", [True, False], ids=["list", "single_name"])
def test_load_components_imports_named_plugin_in_process(tmp_path, monkeypatch, as_list):
    pkg = tmp_path / "my_mixer_plugin"
    pkg.mkdir()
    (pkg / "__init__.py").write_text(textwrap.dedent('''
        import torch.nn as nn
        from decomarl.registry import mixers

        @mixers.register("tests_max_mixer")
        class MaxMixer(nn.Module):
            def __init__(self, n_agents, state_dim, **_):
                super().__init__()

            def forward(self, qs, states):
                return qs.max(-1, keepdim=True).values
    '''))
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delitem(sys.modules, "my_mixer_plugin", raising=False)
    assert "tests_max_mixer" not in mixers
    try:
        load_components(["my_mixer_plugin"] if as_list else "my_mixer_plugin")  # `with plugins=my_mixer_plugin`
        assert "tests_max_mixer" in mixers
        out = mixers.get("tests_max_mixer")(3, 2)(torch.tensor([[1.0, 5.0, 2.0]]), torch.zeros(1, 2))
        assert out.tolist() == [[5.0]]
    finally:
        mixers._items.pop("tests_max_mixer", None)
        sys.modules.pop("my_mixer_plugin", None)


def test_load_components_unknown_plugin():
    with pytest.raises(RegistryError, match="plugins: cannot import 'no_such_module_xyz'"):
        load_components(["no_such_module_xyz"])


# ---------------------------------------------------------------------------------- Registry
def test_registry_register_get_and_decorator():
    reg = Registry("widget")

    @reg.register("b")
    class B:
        pass

    class A:
        pass

    assert reg.register("a", A) is A
    assert reg.get("a") is A and reg.get("b") is B
    assert "a" in reg and "c" not in reg
    assert reg.names() == ["a", "b"]
    reg.register("a", A)  # the same object again is fine


def test_registry_duplicate_name_is_an_error():
    reg = Registry("widget")
    reg.register("a", int)
    with pytest.raises(RegistryError, match="widget 'a' is already registered"):
        reg.register("a", float)
    with pytest.raises(RegistryError):
        reg.register("a")(str)
    assert reg.get("a") is int  # the first one stays


def test_registry_unknown_name_lists_available():
    reg = Registry("widget")
    reg.register("zeta", 1)
    reg.register("alpha", 2)
    with pytest.raises(RegistryError) as e:
        reg.get("beta")
    assert str(e.value) == "unknown widget 'beta'; available: alpha, zeta"  # plain line, no KeyError quotes
    assert isinstance(e.value, KeyError)
    with pytest.raises(RegistryError, match=r"available: \(none\)"):
        Registry("empty").get("x")


def test_builtin_components_registered():
    load_components()
    assert "q_learner" in learners
    assert {"qmix", "vdn"} <= set(mixers.names())
    with pytest.raises(RegistryError, match="unknown learner 'nope'.*q_learner"):
        learners.get("nope")
