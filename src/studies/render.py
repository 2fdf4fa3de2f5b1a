"""GIF of a run's learned policy: ``python -m decomarl render <run dir> [--step N] [--episodes 3]
[--out policy.gif] [--fps 20] [--every 1] [--no-label]``.

The run's own config (its ``config.json``, as the run used it) builds the runner, controller and
learner as ``run.py`` does; the learner loads the run's latest checkpoint, or with ``--step N`` the
saved step closest to N. ``--episodes`` greedy test-mode episodes are played as the runner plays its
test episodes, seeded as the run seeds its test phases (``test_seed``, ``test_seeding``; so episode
``i`` is the run's test episode ``i`` at that checkpoint), on an env built from the same ``env_args``
(``render_mode`` set to ``rgb_array`` for the adapters that take one: gym_split, pettingzoo).

Frames are the adapters' ``render()``, at the env's own size, each with a small ``EP <episode>
T <step>`` label in its top-left corner (``--no-label``: untouched). Every episode gives its start
state and the state after each step, ``length + 1`` frames (``--every K``: the states at steps 0, K,
2K, ... and the last state), and the episodes follow one another in one GIF with no separator
frames, at ``--fps`` frames a second (GIF stores 10 ms units). The label makes every frame differ
from the one before, so the GIF holds exactly those frames; without it a GIF keeps a frame that
repeats the one before as a longer showing of that one (same timing, fewer frames in the file).
Frames are written as they come, each held as a 256-colour image (W x H bytes) until the file is
closed: use ``--every`` for long MuJoCo episodes (3 x 1,000 Swimmer steps at 480 x 480 hold 0.7 GB).

Headless: pygame draws with ``SDL_VIDEODRIVER=dummy`` (set here unless set); MuJoCo renders through
EGL, else OSMesa (``envs/headless.py``). Exit codes: 0 written; 2 bad input (run dir, its
config.json or checkpoints, arguments); 1 no frames can be drawn here (the one-line message says
what to install or set) or the policy failed. Needs ``imageio`` (``pip install -e '.[render]'``).
"""
from __future__ import annotations

import os

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")  # before anything imports pygame (envs/headless.py)
os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")

import argparse  # noqa: E402
import contextlib  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import warnings  # noqa: E402
from dataclasses import dataclass, field  # noqa: E402
from typing import Any, Callable, Sequence  # noqa: E402

# Sacred imports pkg_resources, whose deprecation warning would break the one-line error contract
warnings.filterwarnings("ignore", message="pkg_resources is deprecated", category=UserWarning)

import numpy as np  # noqa: E402
import torch  # noqa: E402

from ..config.loader import CONFIG_DIR, ConfigError, available, build_config, merge, read_yaml  # noqa: E402
from ..config.view import FrozenConfig  # noqa: E402
from ..envs.base import EnvInfo, MultiAgentEnv  # noqa: E402
from ..envs.headless import RenderUnavailable  # noqa: E402
from ..errors import CheckpointError, RunError  # noqa: E402
from ..registry import RegistryError, controllers, learners, load_components, runners  # noqa: E402
from ..training.trainer import set_seed  # noqa: E402
from ..runners.episode_runner import EpisodeRunner, test_seeds  # noqa: E402
from ..runners.make_env import make_env  # noqa: E402
from ..runners.parallel_runner import ParallelRunner  # noqa: E402
from ..runners.vec_env import InProcessVecEnv  # noqa: E402
from ..training.checkpoint import (FILE, check_fits, check_meta, check_weights_finite, checkpoint_steps,
                               load_checkpoint, run_meta)  # noqa: E402

PROG = "decomarl render"
REQUIRED_KEYS = ("env", "env_args", "runner", "mac", "learner", "seed", "test_seed")


# ----------------------------------------------------------------------------- config
def read_run_config(run_dir: str) -> dict[str, Any]:
    """The run's ``config.json``; a one-line ``ConfigError`` when ``run_dir`` is not a run."""
    if not os.path.isdir(run_dir):
        raise ConfigError(f"{run_dir}: no such run directory")
    path = os.path.join(run_dir, "config.json")
    if not os.path.isfile(path):
        raise ConfigError(f"{run_dir}: not a run directory (no config.json)")
    try:
        with open(path) as f:
            config = json.load(f)
    except (OSError, json.JSONDecodeError) as e:
        raise ConfigError(f"{path}: unreadable ({' '.join(str(e).split())})") from None
    if not isinstance(config, dict):
        raise ConfigError(f"{path}: not a DecoMARL run config (expected a mapping)")
    missing = [k for k in REQUIRED_KEYS if k not in config]
    if missing:
        raise ConfigError(f"{path}: not a DecoMARL run config (no {missing[0]!r})")
    return config


def today_defaults(run_dir: str) -> dict[str, Any]:
    """The defaults today's configs give the run's alg x env (default.yaml <- env <- alg), the names
    read from the run dir's place ``sacred/<env>/<alg>/<id>``; default.yaml alone when those are not
    shipped configs."""
    path = os.path.abspath(run_dir)
    alg, env = os.path.basename(os.path.dirname(path)), os.path.basename(os.path.dirname(os.path.dirname(path)))
    try:
        if alg in available("algs") and env in available("envs"):
            return build_config(alg, env, {})
    except ConfigError:
        pass
    return read_yaml(os.path.join(CONFIG_DIR, "default.yaml"))


def complete_config(config: dict[str, Any], run_dir: str) -> tuple[dict[str, Any], list[str]]:
    """``config`` with the keys that today's configs declare and the run's config.json predates, at
    their defaults (a key added since keeps the behaviour from before it existed); and those keys."""
    defaults = today_defaults(run_dir)
    added = [k for k in _keys(defaults) if not _has(config, k)]
    return merge(defaults, config), added


def _keys(d: dict[str, Any], prefix: str = "") -> list[str]:
    """Every key of a nested mapping, dotted (``env_args``, ``env_args.n_pistons``, ...)."""
    out = []
    for k, v in d.items():
        out.append(prefix + k)
        if isinstance(v, dict):
            out += _keys(v, f"{prefix}{k}.")
    return out


def _has(config: dict[str, Any], dotted: str) -> bool:
    """``config`` sets ``dotted`` (or a non-mapping value above it, which replaces the whole key)."""
    node: Any = config
    for part in dotted.split("."):
        if not isinstance(node, dict):
            return True
        if part not in node:
            return False
        node = node[part]
    return True


def render_configs(config: dict[str, Any]) -> tuple[FrozenConfig, FrozenConfig]:
    """(the config the runner and learner are built from, the one the rendering env is built from).

    The runner gets one env in this process and one test env (``batch_size_run`` and
    ``test_nepisode`` 1: its own envs are not played), no compiled losses (no updates run) and the
    CPU (a run trained on a GPU renders anywhere)."""
    base = {**config, "batch_size_run": 1, "test_nepisode": 1, "device": "cpu"}
    if "compile" in base:
        base["compile"] = False
    env_args = dict(base["env_args"] or {})
    if "render_mode" in env_args:
        env_args["render_mode"] = "rgb_array"
    return FrozenConfig(base), FrozenConfig({**base, "env_args": env_args})


def check_checkpoints(run_dir: str) -> None:
    models = os.path.join(run_dir, "models")
    if not os.path.isdir(models) or not checkpoint_steps(models):
        raise ConfigError(f"{run_dir}: no checkpoints (models/<t_env>/{FILE}); the run saved none "
                          f"(save_model: false, or it stopped before its first save)")


# ----------------------------------------------------------------------------- policy
@dataclass
class Policy:
    """The run's runner with its controller, loaded from one checkpoint."""

    runner: Any
    checkpoint: str
    t_env: int


def load_policy(cfg: FrozenConfig, run_dir: str, step: int) -> Policy:
    """Runner, controller and learner built as ``run.py`` builds them (the components loaded); the
    learner loads the checkpoint at ``step`` (0: the latest), checked as a resume checks it."""
    torch.set_num_threads(int(cfg.get("torch_threads", 1)))
    set_seed(int(cfg.seed))
    runner = runners.get(cfg.runner)(cfg)
    try:
        if not isinstance(runner, (EpisodeRunner, ParallelRunner)):
            raise ConfigError(f"runner: {cfg.runner!r} is not an episode or parallel runner, whose test "
                              f"episodes this renders")
        mac = controllers.get(cfg.mac)(runner.info, cfg)
        runner.setup(mac)
        learner = learners.get(cfg.learner)(mac, runner.info, cfg)
        path, ckpt = load_checkpoint(run_dir, step, warn=lambda m: print(f"{PROG}: warning: {m}", file=sys.stderr))
        check_weights_finite(path, ckpt)
        check_meta(path, ckpt, run_meta(cfg, runner.info))
        check_fits(path, ckpt["learner"], learner.state_dict())
        try:
            learner.load_state_dict(ckpt["learner"])
        except (KeyError, RuntimeError, ValueError) as e:
            raise CheckpointError(f"{path}: does not fit this learner ({str(e).splitlines()[0]})") from None
        runner.t_env = int(ckpt["t_env"])
    except BaseException:
        runner.close()
        raise
    return Policy(runner, path, runner.t_env)


def play(runner: Any, env: MultiAgentEnv, seed: int | None) -> tuple[float, int]:
    """(return, length) of one test-mode episode on ``env`` from ``seed``, played as ``runner``
    plays its test episodes."""
    if isinstance(runner, ParallelRunner):
        _, returns, lengths = runner._episodes(InProcessVecEnv([env]), [seed], test_mode=True)
        return float(returns[0]), int(lengths[0])
    rec, returns = runner.run(test_mode=True, env=env, seed=seed)
    return float(returns[0]), int(rec.length)


# ----------------------------------------------------------------------------- frames
# 3 x 5 pixel glyphs of the frame label, rows top to bottom
GLYPHS = {
    "0": ("111", "101", "101", "101", "111"), "1": ("010", "110", "010", "010", "111"),
    "2": ("111", "001", "111", "100", "111"), "3": ("111", "001", "111", "001", "111"),
    "4": ("101", "101", "111", "001", "001"), "5": ("111", "100", "111", "001", "111"),
    "6": ("111", "100", "111", "101", "111"), "7": ("111", "001", "010", "010", "010"),
    "8": ("111", "101", "111", "101", "111"), "9": ("111", "101", "111", "001", "111"),
    "E": ("111", "100", "110", "100", "111"), "P": ("110", "101", "110", "100", "100"),
    "T": ("111", "010", "010", "010", "010"), " ": ("000",) * 5,
}


def label_mask(text: str, scale: int = 2) -> np.ndarray:
    """(H, W) bool: ``text`` (characters of ``GLYPHS``) in pixels, with a ``scale``-pixel margin."""
    cols = []
    for ch in text:
        cols += [np.array([[c == "1" for c in row] for row in GLYPHS[ch]]), np.zeros((5, 1), bool)]
    bitmap = np.kron(np.concatenate(cols[:-1], axis=1), np.ones((scale, scale), bool))
    return np.pad(bitmap, scale)


def labelled(frame: np.ndarray, episode: int, step: int) -> np.ndarray:
    """A copy of ``frame`` with ``EP <episode> T <step>`` in white on black in its top-left corner."""
    mask = label_mask(f"EP {episode} T {step}")
    h, w = min(mask.shape[0], frame.shape[0]), min(mask.shape[1], frame.shape[1])
    out = frame.copy()
    out[:h, :w] = np.where(mask[:h, :w, None], 255, 0).astype(np.uint8)
    return out


class FrameRecorder(MultiAgentEnv):
    """``env``, rendering the state after ``reset`` and after every ``every``-th step (and the
    episode's last step) into ``sink``, labelled with the episode (from 1) and step unless
    ``label`` is false. An episode ends as the runners end it: terminated, truncated, or
    ``episode_limit`` steps."""

    def __init__(self, env: MultiAgentEnv, sink: Callable[[np.ndarray], None], every: int = 1,
                 label: bool = True) -> None:
        self.env, self.sink, self.every, self.label = env, sink, int(every), bool(label)
        self.limit = env.get_env_info().episode_limit
        self.episode = self.t = 0

    def _record(self) -> None:
        frame = self.env.render()
        self.sink(labelled(frame, self.episode, self.t) if self.label else frame)

    def reset(self, seed: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        out = self.env.reset(seed=seed)
        self.episode, self.t = self.episode + 1, 0
        self._record()
        return out

    def step(self, actions: Sequence | np.ndarray) -> tuple[float, bool, bool, dict]:
        reward, terminated, truncated, info = self.env.step(actions)
        self.t += 1
        if self.t % self.every == 0 or terminated or truncated or self.t >= self.limit:
            self._record()
        return reward, terminated, truncated, info

    def get_obs(self) -> np.ndarray:
        return self.env.get_obs()

    def get_state(self) -> np.ndarray:
        return self.env.get_state()

    def get_avail_actions(self) -> np.ndarray:
        return self.env.get_avail_actions()

    def get_env_info(self) -> EnvInfo:
        return self.env.get_env_info()

    def close(self) -> None:
        self.env.close()


def frames_per_episode(length: int, every: int = 1) -> int:
    """Frames an episode of ``length`` steps gives: steps 0, every, 2 * every, ... and the last."""
    return 1 + length // every + (1 if length % every else 0)


class GifWriter:
    """Frames -> one looping GIF, written to ``<path>.part`` and renamed once complete."""

    def __init__(self, path: str, fps: float) -> None:
        try:
            import imageio.v3 as iio
        except ImportError:
            raise RenderUnavailable("writing GIFs needs imageio: pip install imageio (or pip install -e '.[render]')") from None
        self.path, self.part = path, path + ".part"
        self.duration_ms = 1000.0 / fps
        self.size: tuple[int, int] | None = None
        self.frames = 0
        self._file = iio.imopen(self.part, "w", plugin="pillow", extension=".gif")

    def __call__(self, frame: np.ndarray) -> None:
        if self.size is None:
            self.size = frame.shape[:2]
        elif frame.shape[:2] != self.size:
            raise RenderUnavailable(f"render() changed the frame size from {self.size} to {frame.shape[:2]}; "
                                    f"a GIF needs one size")
        # bits=8: each frame is kept as a 256-colour palette image (a GIF's own format), 1 byte a pixel
        self._file.write(frame, is_batch=False, duration=self.duration_ms, loop=0, bits=8)
        self.frames += 1

    def finish(self) -> None:
        self._file.close()
        os.replace(self.part, self.path)

    def discard(self) -> None:
        """Drop the frames and the partial file (after a failure)."""
        self._file.images_to_write.clear()  # imageio's pillow writer keeps them until close
        self._file.close()
        if os.path.exists(self.part):
            os.remove(self.part)


# ----------------------------------------------------------------------------- main
@dataclass
class Rendered:
    """What ``render_run`` wrote."""

    path: str
    checkpoint: str
    t_env: int
    size: tuple[int, int]
    frames: int
    seeds: list[int | None] = field(default_factory=list)
    returns: list[float] = field(default_factory=list)
    lengths: list[int] = field(default_factory=list)
    episode_frames: list[int] = field(default_factory=list)


def render_run(run_dir: str, out: str, episodes: int = 3, step: int = 0, fps: float = 20.0, every: int = 1,
               label: bool = True) -> Rendered:
    """Play ``episodes`` test episodes of the run's checkpoint at ``step`` and write them to the GIF ``out``."""
    if not out.lower().endswith(".gif"):
        raise ConfigError(f"--out {out}: expected a .gif file name")
    folder = os.path.dirname(os.path.abspath(out))
    if not os.path.isdir(folder):
        raise ConfigError(f"--out {out}: no such folder {folder}")
    config, added = complete_config(read_run_config(run_dir), run_dir)
    if added:
        print(f"{PROG}: note: {run_dir}/config.json predates {', '.join(added)}; using today's defaults",
              file=sys.stderr)
    check_checkpoints(run_dir)
    cfg, env_cfg = render_configs(config)
    load_components(cfg.get("plugins") or [])
    with contextlib.ExitStack() as stack:
        recorder_env = make_env(env_cfg)
        stack.callback(recorder_env.close)
        seeds = test_seeds(FrozenConfig({**cfg.to_dict(), "test_nepisode": episodes}))
        recorder_env.reset(seed=seeds[0])
        recorder_env.render()  # no off-screen back end: fail here, before the policy is built
        policy = load_policy(cfg, run_dir, step)
        stack.callback(policy.runner.close)
        writer = GifWriter(out, fps)
        stack.push(lambda exc_type, *_: writer.discard() if exc_type else None)
        recorder = FrameRecorder(recorder_env, writer, every, label)
        done = Rendered(out, policy.checkpoint, policy.t_env, (0, 0), 0)
        for seed in seeds:
            before = writer.frames
            ret, length = play(policy.runner, recorder, seed)
            done.seeds.append(seed)
            done.returns.append(ret)
            done.lengths.append(length)
            done.episode_frames.append(writer.frames - before)
        writer.finish()
    done.size, done.frames = (int(writer.size[0]), int(writer.size[1])), writer.frames
    return done


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(prog=f"python -m {PROG}",
                                 description="GIF of greedy test episodes of a run's checkpoint (see the module doc)")
    ap.add_argument("run_dir", help="a run directory (<local_results_path>/sacred/<env>/<alg>/<id>)")
    ap.add_argument("--step", type=int, default=0, help="the saved step closest to this (default 0: the latest)")
    ap.add_argument("--episodes", type=int, default=3, help="test episodes, seeded as the run seeds its test episodes (test_seed, test_seeding)")
    ap.add_argument("--out", default="policy.gif", help="the GIF to write (default policy.gif)")
    ap.add_argument("--fps", type=float, default=20.0, help="frames a second (default 20)")
    ap.add_argument("--every", type=int, default=1, help="render every K-th step (and each episode's last)")
    ap.add_argument("--no-label", dest="label", action="store_false",
                    help="the env's frames untouched, without the episode / step label")
    args = ap.parse_args(argv)
    for name, low in (("step", 0), ("episodes", 1), ("every", 1)):
        if getattr(args, name) < low:
            ap.error(f"--{name}: must be >= {low}, got {getattr(args, name)}")
    if not 0 < args.fps <= 100:
        ap.error(f"--fps: must be in (0, 100] (GIF frames last at least 10 ms), got {args.fps:g}")
    return args


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    try:
        r = render_run(args.run_dir, args.out, args.episodes, args.step, args.fps, args.every, args.label)
    except RenderUnavailable as e:
        print(f"{PROG}: error: {e}", file=sys.stderr)
        return 1
    except ImportError as e:  # the env's package (pettingzoo, gymnasium-robotics, ...) is not installed
        print(f"{PROG}: error: {e} (pip install -e . installs the envs' packages)", file=sys.stderr)
        return 1
    except (ConfigError, RegistryError, CheckpointError, ValueError, FileNotFoundError) as e:
        print(f"{PROG}: error: {e}", file=sys.stderr)
        return 2
    except RunError as e:
        print(f"{PROG}: error: {e}", file=sys.stderr)
        return 1
    print(f"checkpoint {r.checkpoint} (t_env {r.t_env})")
    for i, (s, ret, n, k) in enumerate(zip(r.seeds, r.returns, r.lengths, r.episode_frames), 1):
        print(f"episode {i}: seed {s}, return {ret:.2f}, {n} steps, {k} frames")
    print(f"wrote {r.path}: {len(r.seeds)} episodes, {r.frames} frames of {r.size[1]}x{r.size[0]} at {args.fps:g} fps")
    return 0


if __name__ == "__main__":
    sys.exit(main())
