"""`uid export` / `uidil.export_policy` (issue 40 item 3): a trained policy as an ONNX or TorchScript file that
runs without uidil and plays `Policy.predict`'s deterministic action (normaliser, ensemble mean, tanh mean, action
clipping, observation history)."""

from __future__ import annotations

import re
import shlex
from pathlib import Path

import numpy as np
import pytest
import torch
from typer.testing import CliRunner

import uidil
from uidil.cli import app
from uidil.errors import UidError

runner = CliRunner()
README = Path(__file__).resolve().parents[1] / "README.md"
TOL = 1e-5
#: the three policies: one network, an ensemble of three with the tanh mean, a history of two steps
RUNS = {
    "plain": {},
    "ensemble": {"bc_ensemble": 3, "policy_mean": "tanh"},
    "history": {"bc_history": 2},
}


@pytest.fixture(scope="module")
def runs(d2_demos: Path, tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """Tiny real BC runs (the fast preset), one of each kind in :data:`RUNS`."""
    from uidil.algorithms.run import train_run
    from uidil.config import TrainConfig

    root = tmp_path_factory.mktemp("export-runs")
    out = {}
    for name, extra in RUNS.items():
        cfg = TrainConfig.from_preset("fast", method="bc", demos=str(d2_demos), out=str(root / name), **extra)
        train_run(cfg, progress=False)
        out[name] = root / name
    return out


@pytest.fixture(scope="module")
def observations(d2_demos: Path) -> np.ndarray:
    """64 real observations and the same scaled by 50 (far outside what the networks saw: the clipping acts)."""
    obs = uidil.load_demonstrations(d2_demos).observations[:64].astype(np.float32)
    return np.concatenate([obs, 50 * obs]).astype(np.float32)


def _needs_onnx() -> None:
    pytest.importorskip("onnx", reason="ONNX export needs onnx: pip install 'uidil[export]'")
    pytest.importorskip("onnxruntime", reason="the onnx tests need onnxruntime: pip install 'uidil[export]'")


def _onnx_session(path: Path):
    ort = pytest.importorskip("onnxruntime", reason="the onnx tests need onnxruntime: pip install 'uidil[export]'")
    return ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])


def _exported(policy, path: Path, fmt: str):
    """A callable (obs [, history]) -> outputs as NumPy arrays, running the file ``path`` without uidil."""
    if fmt == "onnx":
        session = _onnx_session(path)
        names = [i.name for i in session.get_inputs()]

        def run(*args: np.ndarray) -> list[np.ndarray]:
            return session.run(None, dict(zip(names, args, strict=True)))

        return run
    module = torch.jit.load(str(path))

    def run(*args: np.ndarray) -> list[np.ndarray]:
        with torch.no_grad():
            got = module(*(torch.from_numpy(a) for a in args))
        return [t.numpy() for t in (got if isinstance(got, tuple) else (got,))]

    return run


@pytest.mark.parametrize("fmt", ["onnx", "torchscript"])
@pytest.mark.parametrize("kind", ["plain", "ensemble"])
def test_the_exported_action_is_predicts(runs, observations, tmp_path, kind, fmt):
    if fmt == "onnx":
        _needs_onnx()
    policy = uidil.load_policy(runs[kind])
    assert len(policy.networks) == (3 if kind == "ensemble" else 1)
    assert policy.networks[0].tanh_mean == (kind == "ensemble")
    if kind == "plain":  # the scaled observations push the unclipped mean outside the bounds: clipping is tested
        raw = policy.mean_action(observations)
        assert (raw > policy.action_high).any() and (raw < policy.action_low).any()
    path = uidil.export_policy(policy, tmp_path / f"policy.{fmt}", format=fmt)
    run = _exported(policy, path, fmt)
    want = policy.predict(observations)[0]
    (got,) = run(observations)
    assert got.dtype == np.float32 and got.shape == want.shape == (128, policy.act_dim)
    np.testing.assert_allclose(got, want, atol=TOL, rtol=0)
    (one,) = run(observations[5:6])  # another batch size than the one traced
    np.testing.assert_allclose(one, want[5:6], atol=TOL, rtol=0)


@pytest.mark.parametrize("fmt", ["onnx", "torchscript"])
def test_a_history_policy_steps_through_an_episode_as_predict_does(runs, observations, tmp_path, fmt):
    """Two rows, 20 steps, next_history fed back; the second row restarts its episode at step 10 (its history is
    then its observation K times, as ObservationHistory fills it); one row's observations are scaled by 50."""
    if fmt == "onnx":
        _needs_onnx()
    policy = uidil.load_policy(runs["history"])
    k = policy.history
    assert k == 2
    run = _exported(policy, uidil.export_policy(policy, tmp_path / f"policy.{fmt}", format=fmt), fmt)
    policy.start_episodes()
    history = None
    for t in range(20):
        obs = np.stack([observations[t], observations[64 + 20 + t]])
        starts = np.array([t == 0, t in (0, 10)])
        if history is None:
            history = np.repeat(obs[:, None, :], k, axis=1)
        history[starts] = obs[starts, None, :]  # an episode's start: its first observation in every slot
        action, history = run(obs, history)
        want = policy.predict(obs, episode_start=starts)[0]
        np.testing.assert_allclose(action, want, atol=TOL, rtol=0, err_msg=f"step {t}")
        assert history.shape == (2, k, policy.obs_dim)
        np.testing.assert_array_equal(history[:, 0], obs)  # newest first
        history = np.array(history)  # writable for the next step's restart


def test_the_onnx_file_records_the_policy(runs, tmp_path):
    from uidil.export import read_metadata

    _needs_onnx()
    policy = uidil.load_policy(runs["history"])
    path = uidil.export_policy(runs["history"], tmp_path / "p.onnx")  # a run folder directly
    meta = _onnx_session(path).get_modelmeta().custom_metadata_map
    assert meta["task"] == "HalfCheetah-v5" == policy.task
    assert (meta["obs_dim"], meta["act_dim"], meta["history"]) == ("17", "6", "2")
    assert meta["uidil_version"] == uidil.__version__
    assert read_metadata(path) == meta
    session = _onnx_session(path)
    assert [i.name for i in session.get_inputs()] == ["obs", "history"]
    assert [o.name for o in session.get_outputs()] == ["action", "next_history"]
    assert session.get_inputs()[0].shape[0] == "batch"  # the dynamic batch axis
    ts = uidil.export_policy(policy, tmp_path / "p.pt", format="torchscript")
    assert read_metadata(ts) == meta


def test_a_policy_file_exports_as_its_run_folder_does(runs, observations, tmp_path):
    _needs_onnx()
    saved = uidil.load_policy(runs["ensemble"]).save(tmp_path / "policy.pt")
    path = uidil.export_policy(saved, tmp_path / "policy.onnx")
    (got,) = _exported(None, path, "onnx")(observations)
    np.testing.assert_allclose(got, uidil.load_policy(saved).predict(observations)[0], atol=TOL, rtol=0)


def test_export_policy_refuses_bad_arguments(runs, tmp_path):
    policy = uidil.load_policy(runs["plain"])
    with pytest.raises(UidError, match=r"unknown format 'tflite'.*Valid: onnx, torchscript"):
        uidil.export_policy(policy, tmp_path / "p.tflite", format="tflite")
    with pytest.raises(UidError, match="takes a uidil.Policy, a run folder or a policy file"):
        uidil.export_policy(42, tmp_path / "p.onnx")  # type: ignore[arg-type]
    with pytest.raises(UidError, match="is a folder"):
        uidil.export_policy(policy, tmp_path, format="torchscript")
    (tmp_path / "p.pt").write_text("mine")
    with pytest.raises(UidError, match="exists"):
        uidil.export_policy(policy, tmp_path / "p.pt", format="torchscript", overwrite=False)
    assert (tmp_path / "p.pt").read_text() == "mine"
    with pytest.raises(UidError, match="does not exist"):
        uidil.export_policy(tmp_path / "nothing", tmp_path / "q.pt", format="torchscript")
    assert not (tmp_path / "q.pt").exists()


def test_onnx_export_without_onnx_says_what_to_install(runs, tmp_path, monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "onnx", None)  # `import onnx` raises ImportError
    with pytest.raises(UidError, match=r"pip install 'uidil\[export\]'"):
        uidil.export_policy(runs["plain"], tmp_path / "p.onnx")
    assert list(tmp_path.iterdir()) == []  # nothing half-written


def _cli(*args: object) -> tuple[int, str]:
    res = runner.invoke(app, [str(a) for a in args])
    return res.exit_code, res.output


def _one_error_line(code: int, out: str, *words: str) -> None:
    assert code == 2, out
    assert "Traceback" not in out, out
    assert out.startswith("error: ") and out.count("\n") == 1, out
    for w in words:
        assert w in out, out


def test_uid_export(runs, observations, tmp_path):
    _needs_onnx()
    out = tmp_path / "X.onnx"
    code, text = _cli("export", runs["plain"], "--format", "onnx", "--out", out)
    assert code == 0, text
    assert out.exists() and "onnx policy for HalfCheetah-v5" in " ".join(text.split())
    code, text = _cli("export", runs["plain"], "--format", "tflite", "--out", tmp_path / "X.tflite")
    _one_error_line(code, text, "unknown format 'tflite'", "onnx, torchscript")
    assert not (tmp_path / "X.tflite").exists()
    before = out.read_bytes()
    code, text = _cli("export", runs["ensemble"], "--out", out)  # onnx by default
    _one_error_line(code, text, f"{out} exists", "--overwrite")
    assert out.read_bytes() == before
    code, text = _cli("export", runs["ensemble"], "--out", out, "--overwrite", "--checkpoint", "best")
    assert code == 0, text
    (got,) = _exported(None, out, "onnx")(observations)
    np.testing.assert_allclose(
        got, uidil.load_policy(runs["ensemble"], "best").predict(observations)[0], atol=TOL, rtol=0
    )
    code, text = _cli("export", runs["history"], "--format", "torchscript", "--out", tmp_path / "h.pt")
    assert code == 0 and "history 2" in " ".join(text.split()), text
    code, text = _cli("export", tmp_path / "no-run", "--out", tmp_path / "n.onnx")
    _one_error_line(code, text, "does not exist")


def test_the_readme_deploy_example_runs(runs, tmp_path, monkeypatch):
    """The README's "Deploy a policy without uidil": its `uid export` line, then its onnxruntime lines."""
    _needs_onnx()
    text = README.read_text()
    section = text[text.index("### Deploy a policy without uidil") :]
    shell = re.search(r"```bash\n(.*?)```", section, re.S).group(1).strip()
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    args = shlex.split(shell)
    assert args[:2] == ["uid", "export"]
    monkeypatch.chdir(tmp_path)
    (tmp_path / "runs").mkdir()
    (tmp_path / "runs" / "api-uid").symlink_to(runs["plain"], target_is_directory=True)
    res = runner.invoke(app, args[1:])
    assert res.exit_code == 0, res.output
    scope: dict = {"__name__": "readme"}
    exec(compile(code, "README.md", "exec"), scope)
    assert scope["action"].shape == (1, 6)


@pytest.mark.parametrize("fmt", ["onnx", "torchscript"])
def test_no_normaliser_and_uneven_bounds(tmp_path, fmt):
    """A policy without the observation normaliser, with bounds of their own per dimension (built in memory)."""
    if fmt == "onnx":
        _needs_onnx()
    from uidil.api import Policy
    from uidil.nets import GaussianPolicy

    torch.manual_seed(0)
    net = GaussianPolicy(5, 3, (8,), obs_norm=False).eval()
    with torch.no_grad():
        net.mu[-1].weight.mul_(300)  # outputs of a few units: the bounds clip them
    low, high = np.array([-0.5, -2.0, 0.0]), np.array([0.25, 2.0, 3.0])
    policy = Policy([net], task="HalfCheetah-v5", env_kwargs=None, action_low=low, action_high=high)
    obs = np.random.default_rng(0).normal(size=(50, 5)).astype(np.float32) * 3
    want = policy.predict(obs)[0]
    assert (want == low).any() and (want == high).any() and ((want > low) & (want < high)).any()
    (got,) = _exported(policy, uidil.export_policy(policy, tmp_path / f"p.{fmt}", format=fmt), fmt)(obs)
    np.testing.assert_allclose(got, want, atol=TOL, rtol=0)
