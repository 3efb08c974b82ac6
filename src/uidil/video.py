"""Videos of a saved policy's evaluation episodes (``pip install "uidil[video]"``).

Frames come from gymnasium's ``render_mode="rgb_array"``, which MuJoCo draws offscreen with
OpenGL through one of two backends, chosen by the ``MUJOCO_GL`` environment variable:

- ``egl``: needs ``libegl1`` (with ``libgl1``), and for rendering without a GPU Mesa's software
  driver, ``libegl-mesa0`` and ``libgl1-mesa-dri``:
  ``apt-get install -y libegl1 libgl1 libegl-mesa0 libgl1-mesa-dri``. With an NVIDIA GPU its
  driver provides EGL.
- ``osmesa``: needs ``libosmesa6`` (``apt-get install -y libosmesa6``); slower, CPU only.

When ``MUJOCO_GL`` is not set, :func:`rendering_backend` tries ``egl`` and then ``osmesa``, each in a
short subprocess (an OpenGL platform, once loaded, cannot be changed in a process), and sets
``MUJOCO_GL`` to the first that renders. When none does, a :class:`UidError` says what to install.
The episodes are those of ``uid eval`` (the policy's mean action, episode ``i`` reset with
``seed + i``, actions clipped to the action space), so the returns match its returns.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np

from uidil.errors import UidError
from uidil.fileio import atomic_path
from uidil.history import start_episodes

INSTALL_HINT = 'pip install -e ".[video]" in a clone of uidil, or pip install "uidil[video]"'
#: backends tried in order when MUJOCO_GL is not set, and the Debian packages each needs
BACKENDS = ("egl", "osmesa")
PACKAGES = {
    "egl": "apt-get install -y libegl1 libgl1 libegl-mesa0 libgl1-mesa-dri",
    "osmesa": "apt-get install -y libosmesa6",
    "glfw": "a display (X server or Xvfb) and apt-get install -y libglfw3",
}

# Renders one frame of an empty MuJoCo model: proof that the backend works on this machine.
_PROBE = """
import mujoco
model = mujoco.MjModel.from_xml_string("<mujoco/>")
renderer = mujoco.Renderer(model, 16, 16)
renderer.update_scene(mujoco.MjData(model))
assert renderer.render().shape == (16, 16, 3)
renderer.close()
"""


def _probe(backend: str) -> str | None:
    """None when ``backend`` renders here, else the last line of its error."""
    env = {**os.environ, "MUJOCO_GL": backend}
    env.pop("PYOPENGL_PLATFORM", None)  # mujoco sets it to match MUJOCO_GL
    try:
        proc = subprocess.run([sys.executable, "-c", _PROBE], env=env, capture_output=True, text=True, timeout=60)
    except subprocess.TimeoutExpired:
        return "timed out after 60 s"
    if proc.returncode == 0:
        return None
    lines = [line for line in proc.stderr.strip().splitlines() if line.strip()]
    return lines[-1] if lines else f"exit code {proc.returncode}"


#: backends that rendered in a probe of this process (a probe costs a subprocess: about a second)
_VERIFIED: set[str] = set()


def _verified(backend: str) -> str | None:
    """None when ``backend`` renders here (probed once per process), else its error."""
    if backend in _VERIFIED:
        return None
    error = _probe(backend)
    if error is None:
        _VERIFIED.add(backend)
    return error


def rendering_backend() -> str:
    """The MuJoCo OpenGL backend to render with (``MUJOCO_GL`` when set, else the first of ``egl``,
    ``osmesa`` that works here), exported as ``MUJOCO_GL`` for this process."""
    requested = os.environ.get("MUJOCO_GL") or None
    if requested is not None:
        if requested not in PACKAGES:
            raise UidError(
                f"MUJOCO_GL={requested!r} is not an offscreen backend uidil knows; set it to one of "
                f"{', '.join(PACKAGES)} or unset it to let uidil pick"
            )
        error = _verified(requested)
        if error is not None:
            raise UidError(
                f"MuJoCo cannot render with MUJOCO_GL={requested} ({error}): install it "
                f"({PACKAGES[requested]}) or unset MUJOCO_GL to try {' and '.join(BACKENDS)}"
            )
        return requested
    errors = {}
    for backend in BACKENDS:
        errors[backend] = _verified(backend)
        if errors[backend] is None:
            os.environ["MUJOCO_GL"] = backend
            return backend
    tried = "; ".join(f"{b}: {e}" for b, e in errors.items())
    raise UidError(
        f"no OpenGL backend can render MuJoCo offscreen here (tried {tried}). Install one: "
        f"for EGL `{PACKAGES['egl']}`, or for OSMesa `{PACKAGES['osmesa']}`"
    )


def _writer_module() -> Any:
    try:
        import imageio_ffmpeg
    except ImportError:
        raise UidError(f"writing videos needs imageio-ffmpeg: {INSTALL_HINT}") from None
    return imageio_ffmpeg


def _check_args(
    path: Path,
    episodes: int,
    seed: int,
    fps: int | None,
    width: int,
    height: int,
    max_episode_steps: int | None,
    overwrite: bool,
) -> None:
    if path.suffix.lower() != ".mp4":
        raise UidError(f"the video file must end in .mp4, got {path.name!r}")
    if path.is_dir():
        raise UidError(f"{path} is a folder; give a file name such as {path / 'episodes.mp4'}")
    if path.exists() and not overwrite:
        raise UidError(f"{path} already exists; pass overwrite=True (--overwrite) to replace it")
    if episodes <= 0:
        raise UidError(f"episodes must be positive, got {episodes}")
    if seed < 0:
        raise UidError(f"seed must be a non-negative integer, got {seed}")
    if fps is not None and fps <= 0:
        raise UidError(f"fps must be positive, got {fps}")
    for name, size in (("width", width), ("height", height)):
        if size < 16 or size % 2:
            raise UidError(
                f"{name} must be an even number of pixels, at least 16 (the H.264 video needs it), got {size}"
            )
    if max_episode_steps is not None and max_episode_steps <= 0:
        raise UidError(f"max_episode_steps must be positive, got {max_episode_steps}")


def _render_env(task: str, env_kwargs: dict[str, Any], width: int, height: int):
    from uidil.envs.registry import make_env

    try:
        env = make_env(task, env_kwargs, render_mode="rgb_array", width=width, height=height)
    except UidError as exc:
        raise UidError(f"task {task} cannot render frames of {width}x{height} pixels: {exc}") from None
    if env.render_mode != "rgb_array":
        env.close()
        raise UidError(f"task {task} does not render frames (render_mode rgb_array)")
    return env


def _frame(env: Any, task: str, width: int, height: int) -> np.ndarray:
    try:
        frame = env.render()
    except Exception as exc:  # noqa: BLE001 - OpenGL failures come as many types
        raise UidError(
            f"rendering {task} failed with MUJOCO_GL={os.environ.get('MUJOCO_GL')}: {type(exc).__name__}: {exc}"
        ) from None
    frame = np.asarray(frame)
    if frame.shape != (height, width, 3):
        raise UidError(f"task {task} rendered a frame of shape {frame.shape}, expected ({height}, {width}, 3)")
    return np.ascontiguousarray(frame, dtype=np.uint8)


def _play(env: Any, actor: Any, seed: int, task: str, width: int, height: int, write: Any) -> tuple[float, int]:
    """One episode of the mean action, each frame sent to ``write``; returns (return, steps)."""
    low, high = env.action_space.low.astype(np.float64), env.action_space.high.astype(np.float64)
    obs, _ = env.reset(seed=seed)
    start_episodes(actor)
    write(_frame(env, task, width, height))
    ret, steps, done = 0.0, 0, False
    while not done:
        action = actor.mean_action(np.asarray(obs, np.float32)[None])[0]
        obs, reward, terminated, truncated, _ = env.step(np.clip(np.asarray(action, np.float64), low, high))
        ret, steps, done = ret + float(reward), steps + 1, bool(terminated or truncated)
        write(_frame(env, task, width, height))
    return ret, steps


def record_video(
    run_dir: str | Path,
    path: str | Path,
    episodes: int = 1,
    seed: int = 12345,
    fps: int | None = None,
    width: int = 480,
    height: int = 480,
    max_episode_steps: int | None = None,
    overwrite: bool = False,
    checkpoint: str = "latest",
) -> dict[str, Any]:
    """Render ``episodes`` evaluation episodes of a run's saved policy into one H.264 ``.mp4``.

    ``fps`` defaults to the task's ``render_fps`` (real time); ``max_episode_steps`` shortens the
    episodes (default: the run's task limit). The file is written atomically. Returns ``path``,
    ``task``, ``backend``, ``fps``, ``width``, ``height``, ``returns`` and ``lengths`` (per episode)
    and ``frames`` (the number written: each episode's first frame plus one per step).
    """
    from uidil.evaluate import load_policy

    path = Path(path)
    _check_args(path, episodes, seed, fps, width, height, max_episode_steps, overwrite)
    ffmpeg = _writer_module()
    cfg, actor = load_policy(run_dir, checkpoint)
    env_kwargs = dict(cfg.env_kwargs)
    if max_episode_steps is not None:
        env_kwargs["max_episode_steps"] = max_episode_steps
    backend = rendering_backend()
    env = _render_env(cfg.task, env_kwargs, width, height)
    fps = fps or int(env.metadata.get("render_fps") or 30)
    returns, lengths, frames = [], [], 0
    try:
        with atomic_path(path) as tmp:
            writer = ffmpeg.write_frames(
                str(tmp), (width, height), fps=fps, codec="libx264", macro_block_size=2, output_params=["-f", "mp4"]
            )
            writer.send(None)  # start ffmpeg

            def write(frame: np.ndarray) -> None:
                nonlocal frames
                writer.send(frame)
                frames += 1

            try:
                for i in range(episodes):
                    ret, steps = _play(env, actor, seed + i, cfg.task, width, height, write)
                    returns.append(ret)
                    lengths.append(steps)
            finally:
                writer.close()
    except OSError as exc:
        raise UidError(f"cannot write {path}: {exc.strerror or exc}; choose another file") from None
    finally:
        env.close()
    return {
        "path": str(path),
        "task": cfg.task,
        "backend": backend,
        "fps": fps,
        "width": width,
        "height": height,
        "returns": returns,
        "lengths": lengths,
        "frames": frames,
    }
