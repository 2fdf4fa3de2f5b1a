"""Config layering: ``extends`` in every kind of YAML (several bases, profiles, cycles), and no
shipped file restating a value it already inherits."""
from __future__ import annotations

import ast
import copy
import os
from typing import Any, Iterator

import pytest

from decomarl.config import loader
from decomarl.config.loader import ConfigError, available, build_config, layer_paths, merge, read_yaml


def _leaves(d: dict[str, Any], prefix: tuple[str, ...] = ()) -> Iterator[tuple[str, ...]]:
    for k, v in d.items():
        if isinstance(v, dict) and v:
            yield from _leaves(v, prefix + (k,))
        else:
            yield prefix + (k,)


def _without(d: dict[str, Any], key: tuple[str, ...]) -> dict[str, Any]:
    d = copy.deepcopy(d)
    node = d
    for part in key[:-1]:
        node = node[part]
    del node[key[-1]]
    return d


def restated() -> list[str]:
    """``file: key`` for every value of a shipped YAML (but default.yaml, which declares every key)
    whose removal changes the merged config of no alg x env pair that reads the file."""
    pairs = [layer_paths(a, e) for a in available("algs") for e in available("envs")]
    layers: dict[str, dict[str, Any]] = {}
    for paths in pairs:
        for p in paths:
            if p not in layers:
                layers[p] = {k: v for k, v in read_yaml(p).items() if k != "extends"}

    def merged(paths: list[str], drop: tuple[str, tuple[str, ...]] | None = None) -> dict[str, Any]:
        cfg: dict[str, Any] = {}
        for p in paths:
            cfg = merge(cfg, _without(layers[p], drop[1]) if drop and p == drop[0] else layers[p])
        return cfg

    default = os.path.join(loader.CONFIG_DIR, "default.yaml")
    out = []
    for path, layer in layers.items():
        if path == default:
            continue
        users = [paths for paths in pairs if path in paths]
        for key in _leaves(layer):
            if all(merged(paths) == merged(paths, (path, key)) for paths in users):
                out.append(f"{os.path.relpath(path, loader.CONFIG_DIR)}: {'.'.join(key)}")
    return out


def test_no_shipped_yaml_restates_an_inherited_value():
    assert restated() == []


def test_restated_values_are_found(tmp_path, monkeypatch):
    """The check above can fail: a tuned file setting QMIX's own lr, and an env file repeating its
    base's value, are both reported."""
    config = _config_copy(tmp_path, monkeypatch)
    (config / "algs" / "qmix").mkdir(exist_ok=True)
    with open(config / "algs" / "qmix" / "pistonball.yaml", "a") as f:
        f.write(f"\nlr: {build_config('qmix', 'pistonball', {})['lr']}\n")
    with open(config / "envs" / "swimmer_10x2.yaml", "a") as f:
        f.write("test_nepisode: 8\n")
    found = restated()
    assert "algs/qmix/pistonball.yaml: lr" in found and "envs/swimmer_10x2.yaml: test_nepisode" in found


def _config_copy(tmp_path, monkeypatch):
    import shutil
    config = tmp_path / "config"
    shutil.copytree(loader.CONFIG_DIR, config)
    monkeypatch.setattr(loader, "CONFIG_DIR", str(config))
    return config


def test_env_files_extend_profiles_and_each_other():
    names = [os.path.relpath(p, loader.CONFIG_DIR) for p in layer_paths("qmix", "swimmer_10x2")]
    assert names[:5] == ["default.yaml", "profiles/eight_envs.yaml", "profiles/mamujoco.yaml",
                         "envs/swimmer.yaml", "envs/swimmer_10x2.yaml"]
    cfg = build_config("jad3", "swimmer_10x2", {})
    assert cfg["env_args"]["agent_conf"] == "10x2" and cfg["env_args"]["scenario"] == "ManySegmentSwimmer"
    assert cfg["batch_size_run"] == 8 and cfg["test_nepisode"] == 8  # the profile, then envs/swimmer.yaml


def test_several_bases_merge_in_order_each_once(tmp_path, monkeypatch):
    config = _config_copy(tmp_path, monkeypatch)
    (config / "profiles" / "a.yaml").write_text("extends: eight_envs\ntest_nepisode: 3\nlog_interval: 7\n")
    (config / "profiles" / "b.yaml").write_text("extends: eight_envs\ntest_nepisode: 4\n")
    (config / "envs" / "mine.yaml").write_text("extends: [pistonball, a, b]\n")
    paths = [os.path.relpath(p, config) for p in layer_paths("qmix", "mine")]
    assert paths[1:6] == ["envs/pistonball.yaml", "profiles/eight_envs.yaml", "profiles/a.yaml",
                          "profiles/b.yaml", "envs/mine.yaml"]
    cfg = build_config("qmix", "mine", {})
    assert (cfg["test_nepisode"], cfg["log_interval"], cfg["env"]) == (4, 7, "pistonball")


@pytest.mark.parametrize("text, needle", [
    ("extends: nowhere\n", r"mine.yaml: extends: nowhere: no nowhere.yaml beside it"),
    ("extends: [pistonball, 3]\n", r"mine.yaml: extends: expected a config name or a list of names"),
    ("extends: mine2\n", r"'extends' forms a cycle"),
])
def test_a_bad_extends_in_an_env_file_is_an_error(tmp_path, monkeypatch, text, needle):
    """An env file's ``extends`` is followed, never dropped: a base that is not there, a malformed
    list or a cycle is a one-line error naming the file."""
    config = _config_copy(tmp_path, monkeypatch)
    (config / "envs" / "mine.yaml").write_text(text)
    (config / "envs" / "mine2.yaml").write_text("extends: mine\n")
    with pytest.raises(ConfigError, match=needle):
        build_config("qmix", "mine", {})


def test_a_tuned_file_may_extend_another():
    """``algs/<alg>/<env>.yaml`` finds its bases beside it first; what it extends may only change
    declared keys, as the tuned file itself."""
    names = [os.path.relpath(p, loader.CONFIG_DIR) for p in loader.tuned_layers("td3", "swimmer_10x2")]
    assert names == ["algs/td3/swimmer.yaml", "algs/td3/swimmer_10x2.yaml"]
    assert build_config("td3", "swimmer_10x2", {})["gamma"] == 0.9999  # from algs/td3/swimmer.yaml


def test_the_schema_imports_nothing_of_the_loader():
    """config.schema parses specs and config.loader layers files: the loader imports the schema,
    never the other way round (config.tables, which needs both, imports both)."""
    src = os.path.join(os.path.dirname(loader.__file__), "schema.py")
    tree = ast.parse(open(src).read())
    imported = [n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and n.level]
    assert imported == [], imported
