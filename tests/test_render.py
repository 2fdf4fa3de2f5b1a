"""``python -m decomarl render``: GIFs of a real run's checkpoint, their frame counts, the headless
back ends, and one-line errors (bad run dirs, no off-screen GL)."""
from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys

import numpy as np
import pytest

from conftest import ROOT, read_metrics, run_main, sacred_run_dirs

iio = pytest.importorskip("imageio.v3")

QUIET_RUN = ["use_tensorboard=False", "use_tqdm=False", "test_interval=100000", "log_interval=100000"]
PISTONS = 3
EPISODES = 3


def _train(tmp_path, args: list[str]) -> str:
    proc = run_main([*args, f"local_results_path={tmp_path / 'results'}", *QUIET_RUN], str(tmp_path), timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    (run_dir,) = sacred_run_dirs(str(tmp_path / "results"))
    return run_dir


def _final_test(run_dir: str) -> tuple[float, float]:
    """(test_return_mean, test_ep_length_mean) of the run's last test, taken with the weights of
    its last checkpoint (saved right after it)."""
    m = read_metrics(run_dir)
    return m["test_return_mean"]["values"][-1], m["test_ep_length_mean"]["values"][-1]


def _render_cli(args: list[str], env: dict | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "decomarl.studies.render", *args], capture_output=True, text=True,
                          timeout=300, cwd=ROOT, env=env)


EPISODE_LINE = re.compile(r"episode \d+: seed (\d+), return (\S+), (\d+) steps, (\d+) frames")


def _episodes(stdout: str) -> list[dict]:
    """The per-episode lines of the tool's report: seed, return, steps, frames."""
    return [{"seed": int(m[1]), "return": float(m[2]), "steps": int(m[3]), "frames": int(m[4])}
            for m in EPISODE_LINE.finditer(stdout)]


def _frames(path: str) -> np.ndarray:
    return iio.imread(path, index=None, mode="RGB")


@pytest.fixture(scope="module")
def pistonball_run(tmp_path_factory) -> str:
    """A tiny QMIX run on 3-piston Pistonball (20-step episodes), three test seeds, several checkpoints."""
    tmp = tmp_path_factory.mktemp("pistonball")
    return _train(tmp, ["--config=qmix", "--env-config=pistonball", "with", f"env_args.n_pistons={PISTONS}",
                        "env_args.max_cycles=20", "t_max=200", f"test_nepisode={EPISODES}",
                        "save_model_interval=80", "batch_size=2", "buffer_size=10"])


def test_pistonball_gif_holds_the_runs_test_episodes_frame_by_frame(pistonball_run, tmp_path):
    from decomarl.studies.render import render_run

    out = str(tmp_path / "policy.gif")
    r = render_run(pistonball_run, out, episodes=EPISODES, fps=10)
    test_return, test_length = _final_test(pistonball_run)
    # the episodes are the run's own last test episodes: its seeds, its weights, greedy
    assert r.seeds == [1_000_000, 1_000_001, 1_000_002]
    assert np.mean(r.returns) == pytest.approx(test_return, abs=1e-9)
    assert sum(r.lengths) == round(EPISODES * test_length)
    # one frame per state: the start and after every step, no separator frames
    expected = round(EPISODES * test_length) + EPISODES
    assert r.episode_frames == [n + 1 for n in r.lengths] and r.frames == expected
    frames = _frames(out)
    assert frames.shape == (expected, 560, 80 + 40 * PISTONS, 3) and frames.dtype == np.uint8
    assert len({f[40:].tobytes() for f in frames}) > expected // 2  # below the label: the ball and pistons move
    assert iio.immeta(out)["duration"] == 100  # ms at fps 10
    assert not os.path.exists(out + ".part")


def test_every_and_step_pick_frames_and_checkpoint(pistonball_run, tmp_path, capsys):
    from decomarl.studies.render import frames_per_episode, main

    steps = sorted(int(d) for d in os.listdir(os.path.join(pistonball_run, "models")))
    assert len(steps) >= 2
    out = str(tmp_path / "every.gif")
    assert main([pistonball_run, "--step", "1", "--episodes", "2", "--every", "4", "--out", out]) == 0
    report = capsys.readouterr().out
    assert f"models/{steps[0]}/checkpoint.pt (t_env {steps[0]})" in report  # the saved step closest to 1
    episodes = _episodes(report)
    assert [e["frames"] for e in episodes] == [frames_per_episode(e["steps"], 4) for e in episodes]
    assert _frames(out).shape[0] == sum(e["frames"] for e in episodes)
    assert f"wrote {out}: 2 episodes, {sum(e['frames'] for e in episodes)} frames of {80 + 40 * PISTONS}x560 at 20 fps" in report
    assert frames_per_episode(20, 4) == 6 and frames_per_episode(1, 4) == 2 and frames_per_episode(9, 4) == 4


def test_frames_are_the_envs_own_with_a_label_in_the_corner(pistonball_run, tmp_path, capsys):
    from decomarl.envs.pistonball import PistonballEnv
    from decomarl.studies.render import label_mask, main

    plain, labelled = str(tmp_path / "plain.gif"), str(tmp_path / "labelled.gif")
    assert main([pistonball_run, "--episodes", "1", "--no-label", "--out", plain]) == 0
    assert main([pistonball_run, "--episodes", "1", "--out", labelled]) == 0
    capsys.readouterr()
    env = PistonballEnv(n_pistons=PISTONS, max_cycles=20)
    env.reset(seed=1_000_000)
    start = env.render()
    env.close()
    raw, marked = _frames(plain)[0], _frames(labelled)[0]
    np.testing.assert_array_equal(raw, start)  # the test seed's start state, unchanged by the GIF
    box = label_mask("EP 1 T 0")
    outside = np.ones(raw.shape[:2], bool)
    outside[:box.shape[0], :box.shape[1]] = False
    np.testing.assert_array_equal(marked[outside], raw[outside])
    np.testing.assert_array_equal(marked[:box.shape[0], :box.shape[1]], np.repeat(np.where(box, 255, 0)[..., None], 3, 2))


@pytest.fixture(scope="module")
def swimmer_run(tmp_path_factory) -> str:
    """A tiny FACMAC run on ManyAgent Swimmer 2x2 with 6-step episodes and one test seed."""
    tmp = tmp_path_factory.mktemp("swimmer")
    return _train(tmp, ["--config=facmac", "--env-config=swimmer", "with", "env_args.max_episode_steps=6",
                        "t_max=18", "batch_size_run=1", "test_nepisode=1", "updates_per_round=1", "batch_size=6",
                        "buffer_size=100", "compile=False", "save_buffer=False"])


@pytest.mark.slow
def test_swimmer_gif_through_offscreen_gl(swimmer_run, tmp_path):
    """MuJoCo frames through EGL (OSMesa where EGL fails), chosen in a child process on the first frame
    (MuJoCo's software rendering takes ~0.3 s a 480 x 480 frame on a busy CPU: one short episode)."""
    from decomarl.envs.headless import RenderUnavailable
    from decomarl.studies.render import render_run

    out = str(tmp_path / "swimmer.gif")
    try:
        r = render_run(swimmer_run, out, episodes=1)
    except RenderUnavailable as e:
        pytest.skip(f"no off-screen OpenGL for MuJoCo here: {e}")
    test_return, _ = _final_test(swimmer_run)
    assert os.environ.get("MUJOCO_GL")  # the back end chosen for this process
    assert r.returns == [pytest.approx(test_return, abs=1e-9)]
    assert r.lengths == [6]  # time limit only
    frames = _frames(out)
    assert frames.shape == (7, 480, 480, 3) and r.size == (480, 480)
    assert len({f[40:].tobytes() for f in frames}) == 7  # below the label too, every frame differs


@pytest.mark.slow
def test_no_offscreen_gl_is_one_line_naming_what_to_install(swimmer_run, tmp_path):
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM")}
    env["__EGL_VENDOR_LIBRARY_FILENAMES"] = str(tmp_path / "none.json")  # libglvnd finds no EGL driver
    out = str(tmp_path / "none.gif")
    proc = _render_cli([swimmer_run, "--episodes", "1", "--out", out], env=env)
    if proc.returncode == 0:
        pytest.skip("an off-screen GL back end (OSMesa) works here even without an EGL driver")
    assert proc.returncode == 1
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("decomarl render: error: MuJoCo cannot render off-screen: neither EGL nor OSMesa")
    assert "libosmesa6" in lines[0] and "MUJOCO_GL" in lines[0]
    assert not os.path.exists(out) and not os.path.exists(out + ".part")


def test_bad_run_dirs_are_one_line_errors(pistonball_run, tmp_path, capsys):
    from decomarl.studies.render import main

    proc = _render_cli([str(tmp_path / "missing"), "--out", str(tmp_path / "x.gif")])
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == [f"decomarl render: error: {tmp_path / 'missing'}: no such run directory"]

    not_a_run = tmp_path / "empty"
    not_a_run.mkdir()
    no_models = tmp_path / "no_models"
    no_models.mkdir()
    shutil.copy(os.path.join(pistonball_run, "config.json"), no_models / "config.json")
    broken = tmp_path / "broken"
    shutil.copytree(pistonball_run, broken)
    latest = max(os.listdir(broken / "models"), key=int)
    for d in os.listdir(broken / "models"):
        if d != latest:
            shutil.rmtree(broken / "models" / d)
    (broken / "models" / latest / "checkpoint.pt").write_bytes(b"not a checkpoint")
    bad_json = tmp_path / "bad_json"
    bad_json.mkdir()
    (bad_json / "config.json").write_text("{")
    cases = {not_a_run: "not a run directory (no config.json)", no_models: "no checkpoints",
             broken: "not a checkpoint or truncated", bad_json: "config.json: unreadable"}
    for run_dir, message in cases.items():
        assert main([str(run_dir), "--out", str(tmp_path / "x.gif")]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith(f"decomarl render: error: {run_dir}") and message in err[0], err
    assert main([pistonball_run, "--out", str(tmp_path / "x.png")]) == 2
    assert "expected a .gif" in capsys.readouterr().err
    assert not os.path.exists(tmp_path / "x.gif")


def test_config_comes_from_the_run_with_keys_it_predates_at_todays_defaults(pistonball_run, tmp_path):
    from decomarl.studies.render import complete_config, render_configs

    with open(os.path.join(pistonball_run, "config.json")) as f:
        config = json.load(f)
    complete, added = complete_config(config, pistonball_run)
    assert complete == config and added == []
    old = {k: v for k, v in config.items() if k != "grad_norm_clip"}
    old["env_args"] = {k: v for k, v in config["env_args"].items() if k != "ball_mass"}
    old["lr"] = 0.123
    place = str(tmp_path / "sacred" / "pistonball" / "qmix" / "1")  # where the run dir says alg and env
    complete, added = complete_config(old, place)
    assert sorted(added) == ["env_args.ball_mass", "grad_norm_clip"]
    assert complete["grad_norm_clip"] == 50.0  # qmix.yaml's value, not default.yaml's 0.5
    assert complete["env_args"]["ball_mass"] == 0.75 and complete["lr"] == 0.123  # the run's own values stay
    assert complete["env_args"]["n_pistons"] == PISTONS

    runner_cfg, env_cfg = render_configs({**config, "env_args": {"id": "Pendulum-v1", "render_mode": ""}})
    assert runner_cfg.env_args["render_mode"] == "" and env_cfg.env_args["render_mode"] == "rgb_array"
    assert runner_cfg.batch_size_run == env_cfg.batch_size_run == 1 and runner_cfg.test_nepisode == 1


def test_rendering_costs_nothing_until_a_frame_is_asked_for():
    """Envs made for training create no GL context: MuJoCo's renderer opens one on the first frame."""
    from decomarl.envs.gym_split import GymSplitEnv
    from decomarl.envs.mamujoco import MaMuJoCoEnv

    ma = MaMuJoCoEnv(scenario="ManySegmentSwimmer", agent_conf="2x2", max_episode_steps=5)
    gs = GymSplitEnv(id="Swimmer-v5", render_mode="rgb_array")
    try:
        for env, mj in ((ma, ma._mj), (gs, gs._env.unwrapped)):
            env.reset(seed=0)
            env.step(np.zeros((2, env.get_env_info().n_actions)))
            assert mj.mujoco_renderer.viewer is None and not mj.mujoco_renderer._viewers
    finally:
        ma.close()
        gs.close()


def test_gym_split_pygame_env_renders_rgb_frames():
    from decomarl.envs.gym_split import GymSplitEnv

    env = GymSplitEnv(id="Pendulum-v1", render_mode="rgb_array")
    try:
        env.reset(seed=0)
        first = env.render()
        env.step(np.ones((1, 1)))
        second = env.render()
    finally:
        env.close()
    assert first.shape == second.shape == (500, 500, 3) and first.dtype == np.uint8
    assert not np.array_equal(first, second)
