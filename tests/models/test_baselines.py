"""The baseline networks: shapes, which inputs they read, and that the shared loop trains them."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from torch import nn

from laneintent.config import (
    MLPHeadConfig,
    SocialPoolingCNNConfig,
    SocialPoolingLSTMConfig,
    TrainingConfig,
    VanillaCNNConfig,
    parse_section,
)
from laneintent.data.schema import FEATURE_NAMES, SV_SLOTS
from laneintent.errors import ConfigError
from laneintent.models.baselines import (
    MLPHead,
    SocialPoolingCNN,
    SocialPoolingLSTM,
    VanillaCNN,
    split_window,
)
from laneintent.models.training import train_model

SMALL_HEAD = MLPHeadConfig(hidden=(16, 8), batch_norm=(True, False), dropout=(0.1, 0.0))
MODELS = {
    "V-CNN": lambda: VanillaCNN(VanillaCNNConfig(head=SMALL_HEAD)),
    "SP-LSTM": lambda: SocialPoolingLSTM(SocialPoolingLSTMConfig(tv_hidden=8, sv_hidden=4,
                                                                 social=8, head=SMALL_HEAD)),
    "SP-CNN": lambda: SocialPoolingCNN(SocialPoolingCNNConfig(channels=4, tv_hidden=8,
                                                              sv_hidden=4, social=8,
                                                              head=SMALL_HEAD)),
}


def column(name: str) -> int:
    return FEATURE_NAMES.index(name)


def build(name: str) -> nn.Module:
    torch.manual_seed(0)
    return MODELS[name]()


@pytest.mark.parametrize("name", MODELS)
def test_forward_maps_windows_to_three_logits(name: str) -> None:
    model = build(name).eval()
    out = model(torch.randn(5, 20, 36))
    assert out.shape == (5, 3)
    assert torch.isfinite(out).all()
    with pytest.raises(ValueError, match=r"\(N, 20, 36\)"):
        model(torch.randn(5, 20, 35))
    with pytest.raises(ValueError, match=r"\(N, 20, 36\)"):
        model(torch.randn(5, 19, 36))


@pytest.mark.parametrize("name", MODELS)
def test_default_configs_build_and_run(name: str) -> None:
    configs = {"V-CNN": (VanillaCNN, VanillaCNNConfig()),
               "SP-LSTM": (SocialPoolingLSTM, SocialPoolingLSTMConfig()),
               "SP-CNN": (SocialPoolingCNN, SocialPoolingCNNConfig())}
    cls, config = configs[name]
    assert cls(config).eval()(torch.zeros(3, 20, 36)).shape == (3, 3)


def test_split_window_follows_the_feature_order() -> None:
    x = torch.arange(2 * 20 * 36, dtype=torch.float32).reshape(2, 20, 36)
    tv, sv = split_window(x)
    assert tv.shape == (2, 20, 4) and sv.shape == (2, 8, 20, 4)
    torch.testing.assert_close(tv, x[:, :, [column(n) for n in ("y", "d_y", "v_y", "v_x")]])
    for s, slot in enumerate(SV_SLOTS):
        for k, feature in enumerate(("dx", "dy", "dvx", "dvy")):
            torch.testing.assert_close(sv[:, s, :, k], x[:, :, column(f"{slot}_{feature}")])


def test_vanilla_cnn_ignores_surrounding_vehicles() -> None:
    model = build("V-CNN").eval()
    x = torch.randn(4, 20, 36)
    changed = x.clone()
    changed[:, :, 4:] = torch.randn(4, 20, 32)
    torch.testing.assert_close(model(x), model(changed))
    target = x.clone()
    target[:, :, column("v_y")] += 1.0
    assert not torch.allclose(model(x), model(target))


@pytest.mark.parametrize("name", ["SP-LSTM", "SP-CNN"])
def test_social_models_see_each_surrounding_vehicle_and_its_side(name: str) -> None:
    model = build(name).eval()
    x = torch.randn(4, 20, 36)
    for slot in SV_SLOTS:
        changed = x.clone()
        changed[:, :, column(f"{slot}_dy")] += 2.0
        assert not torch.allclose(model(x), model(changed)), slot
    # The grid keeps left and right apart: swapping the two sides changes the prediction.
    mirrored = x.clone()
    for side, other in (("left", "right"), ("left_preceding", "right_preceding"),
                        ("left_following", "right_following")):
        for feature in ("dx", "dy", "dvx", "dvy"):
            a, b = column(f"{side}_{feature}"), column(f"{other}_{feature}")
            mirrored[:, :, a], mirrored[:, :, b] = x[:, :, b], x[:, :, a]
    assert not torch.allclose(model(x), model(mirrored))


@pytest.mark.parametrize("name", MODELS)
def test_a_few_steps_of_the_shared_loop_lower_the_loss(name: str) -> None:
    rng = np.random.default_rng(1)
    x = rng.normal(size=(48, 20, 36)).astype(np.float32)
    y = rng.integers(0, 3, size=48)
    x[:, :, column("v_y")] += (y[:, None] - 1) * 1.5  # left negative, right positive
    model = build(name)
    config = TrainingConfig(epochs=12, batch_size=16, learning_rate=3e-3, device="cpu")
    history = train_model(model, nn.CrossEntropyLoss(), x, y, config, seed=0, progress=False)
    assert len(history.train_loss) == 12
    assert history.train_loss[-1] < 0.8 * history.train_loss[0]
    model.eval()
    with torch.no_grad():
        accuracy = float((model(torch.from_numpy(x)).argmax(1).numpy() == y).mean())
    assert accuracy > 0.6


def test_mlp_head_layers_follow_the_config() -> None:
    head = MLPHead(10, MLPHeadConfig())
    kinds = [type(m).__name__ for m in head.layers]
    assert kinds == ["Linear", "BatchNorm1d", "RReLU", "Dropout",
                     "Linear", "BatchNorm1d", "RReLU", "Dropout",
                     "Linear", "RReLU", "Linear"]
    assert [m.out_features for m in head.layers if isinstance(m, nn.Linear)] == [128, 64, 32, 3]
    assert [m.p for m in head.layers if isinstance(m, nn.Dropout)] == [0.5, 0.15]
    # The authors' AE-MLP head (REFERENCE "Baselines"): PReLU throughout.
    ae_head = MLPHead(64, MLPHeadConfig(hidden=(1024, 256, 64), batch_norm=(True, True, True),
                                        dropout=(0.5, 0.5, 0.15), activation="prelu")).eval()
    assert ae_head(torch.zeros(2, 64)).shape == (2, 3)
    assert sum(isinstance(m, nn.PReLU) for m in ae_head.layers) == 3


def test_head_and_kernel_settings_are_validated() -> None:
    with pytest.raises(ConfigError, match="one entry per hidden layer"):
        MLPHeadConfig(hidden=(8, 4), batch_norm=(True,), dropout=(0.0, 0.0))
    with pytest.raises(ConfigError, match="must be odd"):
        VanillaCNNConfig(kernel_size=4)
    with pytest.raises(ConfigError, match="must be odd"):
        SocialPoolingCNNConfig(kernel_size=2)
    with pytest.raises(ConfigError, match=r"head\.dropout"):
        parse_section(VanillaCNNConfig, {"head": {"dropout": [0.5, 1.0, 0.0]}}, "vcnn")
