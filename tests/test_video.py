"""Videos of evaluation episodes: a tiny GAIL run on HalfCheetah-v5, rendered offscreen to an .mp4."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from uidil import video
from uidil.errors import UidError

imageio_ffmpeg = pytest.importorskip(
    "imageio_ffmpeg", reason='imageio-ffmpeg is not installed: pip install -e ".[video]"'
)

DEMOS = Path(__file__).resolve().parents[1] / "src" / "uidil" / "datasets" / "halfcheetah-v5-d2.h5"


@pytest.fixture(scope="module")
def backend() -> str:
    try:
        return video.rendering_backend()
    except UidError as exc:
        pytest.skip(f"no offscreen rendering backend here: {exc}")


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from uidil.cli import app

    out = tmp_path_factory.mktemp("video") / "run"
    result = CliRunner().invoke(
        app, ["train", "--method", "gail", "--demos", str(DEMOS), "--preset", "fast", "--out", str(out)]
    )
    assert result.exit_code == 0, result.output
    return out


def decode(path: Path) -> tuple[dict, list[np.ndarray]]:
    reader = imageio_ffmpeg.read_frames(str(path))
    meta = next(reader)
    w, h = meta["size"]
    return meta, [np.frombuffer(f, np.uint8).reshape(h, w, 3) for f in reader]


def test_video_of_evaluation_episodes(backend: str, run_dir: Path, tmp_path: Path) -> None:
    from uidil.envs.vector import SerialVecEnv, run_episodes
    from uidil.evaluate import load_policy

    path = tmp_path / "episodes.mp4"
    # software rendering costs about 0.1 s a frame: keep the episodes short
    info = video.record_video(run_dir, path, episodes=2, seed=3, width=64, height=48, max_episode_steps=6)
    assert info["backend"] == backend and info["task"] == "HalfCheetah-v5"
    assert info["lengths"] == [6, 6] and info["frames"] == 2 * 7  # a first frame, then one per step
    assert info["fps"] == 20  # HalfCheetah's real time: dt 0.05 s
    meta, frames = decode(path)
    assert meta["size"] == (64, 48) and meta["fps"] == pytest.approx(20)
    assert len(frames) == 14 and frames[0].shape == (48, 64, 3)
    assert frames[0].std() > 0 and np.abs(frames[0].astype(int) - frames[6].astype(int)).mean() > 0.5  # it moves
    # the same episodes as `uid eval`: mean action, episode i reset with seed + i
    _, actor = load_policy(run_dir)
    venv = SerialVecEnv("HalfCheetah-v5", 2, {"max_episode_steps": 6})
    try:
        returns, _ = run_episodes(venv, actor, 3)
    finally:
        venv.close()
    np.testing.assert_allclose(info["returns"], returns, rtol=1e-5, atol=1e-6)
    with pytest.raises(UidError, match="already exists"):
        video.record_video(run_dir, path, max_episode_steps=2)
    again = video.record_video(run_dir, path, width=32, height=32, max_episode_steps=2, fps=5, overwrite=True)
    assert again["frames"] == 3 and decode(path)[0]["size"] == (32, 32)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["episodes.mp4"]  # no temporary file left


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"path": "x.avi"}, r"must end in \.mp4"),
        ({"episodes": 0}, "episodes must be positive"),
        ({"width": 33}, "width must be an even number"),
        ({"height": 8}, "height must be an even number of pixels, at least 16"),
        ({"fps": 0}, "fps must be positive"),
        ({"seed": -1}, "seed must be a non-negative integer"),
    ],
)
def test_bad_arguments(tmp_path: Path, kwargs: dict, message: str) -> None:
    kwargs = {"path": tmp_path / "v.mp4", **kwargs}
    with pytest.raises(UidError, match=message):
        video.record_video(tmp_path / "no-run", **kwargs)


def test_a_missing_run(tmp_path: Path) -> None:
    with pytest.raises(UidError):
        video.record_video(tmp_path / "no-run", tmp_path / "v.mp4")
    assert not (tmp_path / "v.mp4").exists()


def test_no_backend_says_what_to_install(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(video, "_probe", lambda backend: f"{backend} library not found")
    monkeypatch.setattr(video, "_VERIFIED", set())
    monkeypatch.delenv("MUJOCO_GL", raising=False)
    with pytest.raises(UidError, match=r"tried egl: egl library not found; osmesa: .*libegl1.*libosmesa6"):
        video.rendering_backend()
    monkeypatch.setenv("MUJOCO_GL", "osmesa")
    named = r"MUJOCO_GL=osmesa \(osmesa library not found\): install it \(apt-get install -y libosmesa6\)"
    with pytest.raises(UidError, match=named):
        video.rendering_backend()
    monkeypatch.setenv("MUJOCO_GL", "vulkan")
    with pytest.raises(UidError, match="MUJOCO_GL='vulkan' is not an offscreen backend"):
        video.rendering_backend()


def test_the_probe_reports_a_missing_library() -> None:
    error = video._probe("no-such-backend")
    assert error is not None and error  # mujoco refuses an unknown MUJOCO_GL in the subprocess


def test_uid_eval_video(backend: str, run_dir: Path, tmp_path: Path) -> None:
    from uidil.cli import app

    out = tmp_path / "v.mp4"
    args = ["eval", str(run_dir), "--video", str(out), "--video-steps", "4", "--size", "64x48"]
    res = CliRunner().invoke(app, args)
    assert res.exit_code == 0, res.output
    assert "5 frames" in res.output and out.exists()
    assert decode(out)[0]["size"] == (64, 48)
    res = CliRunner().invoke(app, args)
    assert res.exit_code == 2 and "overwrite" in res.output
    res = CliRunner().invoke(app, ["eval", str(run_dir), "--video", str(out), "--size", "64by48"])
    assert res.exit_code == 2 and "WIDTHxHEIGHT" in res.output
