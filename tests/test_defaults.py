"""The method-dependent defaults (chosen by results/ablation-discriminator): what they are, that run
folders and sweep plans record them as values, and that runs stored before they changed keep theirs."""

import json
import textwrap

import pytest

from uidil.algorithms.methods import METHODS, correction_of, critic_bound, grad_penalty_weight, resolve_defaults
from uidil.config import TrainConfig
from uidil.experiments.spec import load_spec


@pytest.mark.parametrize("method", sorted(n for n, m in METHODS.items() if m.family == "adversarial"))
def test_every_adversarial_method_gets_the_same_gradient_penalty(method):
    # UID and its backbone get the same regularisation by default (the UID authors: 10 for all)
    assert grad_penalty_weight(TrainConfig(method=method)) == 10.0
    assert grad_penalty_weight(TrainConfig(method=method, grad_penalty=0.0)) == 0.0


def test_uid_defaults_to_the_uncorrected_risk_and_pu_gail_to_nnpu():
    for method in ("uid-gail", "uid-wail", "uid-f"):
        assert correction_of(TrainConfig(method=method)) == "none"
    assert correction_of(TrainConfig(method="pu-gail")) == "nnpu"
    assert correction_of(TrainConfig(method="uid-gail", correction="clip")) == "clip"
    # WAIL and UID-WAIL: the same bounded critic
    assert critic_bound(TrainConfig(method="wail")) == critic_bound(TrainConfig(method="uid-wail")) == 5.0


def test_resolved_config_holds_values_only_for_fields_the_method_reads():
    cfg = resolve_defaults(TrainConfig(method="uid-wail"))
    assert (cfg.grad_penalty, cfg.correction, cfg.critic_bound) == (10.0, "none", 5.0)
    gail = resolve_defaults(TrainConfig(method="gail"))
    assert gail.grad_penalty == 10.0 and gail.correction is None and gail.critic_bound is None
    bc = resolve_defaults(TrainConfig(method="bc"))
    assert bc.grad_penalty is None
    explicit = resolve_defaults(TrainConfig(method="uid-gail", grad_penalty=0.0, correction="nnpu"))
    assert (explicit.grad_penalty, explicit.correction) == (0.0, "nnpu")


def test_runs_stored_before_the_change_read_as_what_they_used():
    # config.json of a run made when None meant: no penalty for GAIL-type, 10 for WAIL-type, WAIL unbounded
    old = {"method": "gail", "grad_penalty": None}
    assert TrainConfig.from_dict(old).grad_penalty == 0.0
    assert TrainConfig.from_dict({"method": "uid-gail", "grad_penalty": None, "correction": "nnpu"}).grad_penalty == 0.0
    assert TrainConfig.from_dict({"method": "uid-wail", "grad_penalty": None}).grad_penalty == 10.0
    assert TrainConfig.from_dict({"method": "wail", "critic_bound": None}).critic_bound == 0.0
    # a new configuration from fields keeps None: the method's current default
    assert TrainConfig.from_preset("paper", method="gail").grad_penalty is None
    assert grad_penalty_weight(TrainConfig.from_preset("paper", method="gail")) == 10.0


def test_sweep_plans_record_the_defaults_as_values(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text(
        textwrap.dedent("""
        tasks = ["HalfCheetah-v5"]
        methods = ["gail", "uid-gail", "wail", "pu-gail"]
        seeds = [0]
        steps = 10000
        [settings]
        critic_bound = 5       # an int where the field is a float: accepted as 5.0
        [demo_sets.D2]
        path = "demos.h5"
    """)
    )
    runs = {r.config.method: r.config for r in load_spec(p).runs}
    assert runs["gail"].grad_penalty == runs["uid-gail"].grad_penalty == runs["wail"].grad_penalty == 10.0
    assert runs["uid-gail"].correction == "none" and runs["pu-gail"].correction == "nnpu"
    assert runs["wail"].critic_bound == 5.0 and isinstance(runs["wail"].critic_bound, float)
    assert json.loads(runs["gail"].to_json())["grad_penalty"] == 10.0


def test_uid_without_correction_or_penalty_is_warned_about(capsys):
    from uidil.algorithms.run import warn_unbounded

    assert warn_unbounded(TrainConfig(method="uid-gail", correction="none", grad_penalty=0.0))
    assert "--grad-penalty 10" in capsys.readouterr().err
    assert not warn_unbounded(TrainConfig(method="uid-gail"))  # the defaults: none with a penalty
    assert not warn_unbounded(TrainConfig(method="uid-gail", correction="nnpu", grad_penalty=0.0))
    assert not warn_unbounded(TrainConfig(method="gail", grad_penalty=0.0))
    assert capsys.readouterr().err == ""


def test_a_sweep_made_before_the_change_resumes_and_refuses_only_what_changed():
    from uidil.experiments.sweep import config_differences

    # GAIL never reads correction: the old field default stored in its plan is no difference
    old_gail = TrainConfig.from_dict({"method": "gail", "correction": "nnpu", "grad_penalty": 10.0})
    assert config_differences(old_gail, resolve_defaults(TrainConfig(method="gail"))) == []
    # a UID-GAIL run made with the old defaults is not the run the new defaults plan
    old_uid = TrainConfig.from_dict({"method": "uid-gail", "correction": "nnpu", "grad_penalty": None})
    diff = config_differences(old_uid, resolve_defaults(TrainConfig(method="uid-gail")))
    assert diff == ["correction: 'nnpu' -> 'none'", "grad_penalty: 0.0 -> 10.0"]


def test_gail_reward_forms_and_who_reads_them():
    import torch

    from uidil.algorithms.methods import build_reward
    from uidil.algorithms.reads import fields_read
    from uidil.errors import UidError

    v = torch.tensor([-4.0, 0.0, 3.0])  # logits: D = sigmoid(v)
    d = torch.sigmoid(v)
    paper = build_reward(TrainConfig(method="gail"))(v)
    assert torch.allclose(paper, -torch.log(1 - d), atol=1e-6)  # Algorithm 1
    assert torch.allclose(build_reward(TrainConfig(method="uid-gail", gail_reward="logit"))(v), v)
    assert torch.allclose(build_reward(TrainConfig(method="gail", gail_reward="log-d"))(v), torch.log(d), atol=1e-6)
    # the saturation it is for: far from the demonstrations the paper's reward is ~e^v, the logit stays linear
    assert float(paper[0]) < 0.02
    for method in ("gail", "uid-gail", "pu-gail", "wgail", "2iwil", "ic-gail"):
        assert "gail_reward" in fields_read(method)
    assert "gail_reward" not in fields_read("wail") and "gail_reward" not in fields_read("bc")
    with pytest.raises(UidError, match="logit"):
        build_reward(TrainConfig(method="gail", gail_reward="logits"))
