"""--device: where the networks update. CPU-only machines test the choice and the refusals; a
machine with CUDA also runs the same fast training on the GPU and compares it with the CPU's."""

import json

import pytest
import torch
from typer.testing import CliRunner

from uidil.cli import app
from uidil.device import resolve_device
from uidil.errors import UidError

runner = CliRunner()
DEMOS = "src/uidil/datasets/halfcheetah-v5-d2.h5"
CUDA = torch.cuda.is_available()


def fast(tmp_path, name, *args):
    return runner.invoke(
        app,
        [
            "train",
            "--method",
            "uid-gail",
            "--demos",
            DEMOS,
            "--preset",
            "fast",
            "--steps",
            "4000",
            "--quiet",
            "--out",
            str(tmp_path / name),
            *args,
        ],
    )


def evals(run):
    return [json.loads(x)["eval/return_mean"] for x in (run / "metrics.jsonl").read_text().splitlines()]


def test_resolve_device():
    assert resolve_device("cpu") == torch.device("cpu")
    assert resolve_device("auto").type == ("cuda" if CUDA else "cpu")
    with pytest.raises(UidError, match="unknown device 'tpu'"):
        resolve_device("tpu")
    with pytest.raises(UidError, match="unknown device"):
        resolve_device("cuda:x")


@pytest.mark.skipif(CUDA, reason="this machine has CUDA: the refusal is for machines without it")
def test_cuda_without_a_gpu_is_refused_before_anything_is_written(tmp_path):
    res = fast(tmp_path, "r", "--device", "cuda")
    assert res.exit_code == 2 and "no CUDA device" in res.output and "--device auto" in res.output
    assert not (tmp_path / "r").exists()


def test_auto_runs_and_equals_cpu_here(tmp_path):
    assert fast(tmp_path, "cpu").exit_code == 0
    res = fast(tmp_path, "auto", "--device", "auto")
    assert res.exit_code == 0, res.output
    assert json.loads((tmp_path / "auto/config.json").read_text())["device"] == "auto"
    if not CUDA:
        assert evals(tmp_path / "auto") == evals(tmp_path / "cpu")


def test_offline_methods_do_not_read_it(tmp_path):
    res = runner.invoke(
        app,
        [
            "train",
            "--method",
            "bc",
            "--demos",
            DEMOS,
            "--device",
            "auto",
            "--preset",
            "fast",
            "--out",
            str(tmp_path / "bc"),
        ],
    )
    assert res.exit_code == 2 and "does not read" in res.output


def test_resume_may_change_the_device(tmp_path):
    assert fast(tmp_path, "r").exit_code == 0
    res = runner.invoke(
        app, ["train", "--out", str(tmp_path / "r"), "--resume", "--steps", "6000", "--device", "auto", "--quiet"]
    )
    assert res.exit_code == 0, res.output


@pytest.mark.skipif(not CUDA, reason="needs a CUDA device")
def test_the_same_run_on_the_gpu(tmp_path):
    assert fast(tmp_path, "cpu").exit_code == 0
    res = fast(tmp_path, "gpu", "--device", "cuda")
    assert res.exit_code == 0, res.output
    a, b = evals(tmp_path / "cpu"), evals(tmp_path / "gpu")
    assert len(a) == len(b) and all(x == x for x in b)
    # the same updates up to floating-point rounding: the trained policies act alike
    import uidil

    obs = uidil.load_demonstrations("halfcheetah-v5-d2").observations[:256]
    act_cpu = uidil.load_policy(tmp_path / "cpu").predict(obs)[0]
    act_gpu = uidil.load_policy(tmp_path / "gpu").predict(obs)[0]  # a GPU checkpoint loads on the CPU
    assert abs(act_cpu - act_gpu).max() < 1e-2
    res = runner.invoke(app, ["eval", str(tmp_path / "gpu"), "--episodes", "2"])  # a GPU checkpoint on the CPU
    assert res.exit_code == 0, res.output
