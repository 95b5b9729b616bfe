"""LSTM autoencoder modules: shapes, the encoding is the final hidden state, authors' widths."""

from __future__ import annotations

import pytest
import torch
from torch import nn

from laneintent.models.autoencoder import AutoencoderConfig, LSTMAutoencoder


@pytest.mark.parametrize("linear_bottleneck", [True, False])
@pytest.mark.parametrize("layers", [1, 2])
def test_shapes(linear_bottleneck: bool, layers: int) -> None:
    config = AutoencoderConfig(embedding=12, layers=layers, linear_bottleneck=linear_bottleneck)
    model = LSTMAutoencoder(config)
    x = torch.randn(5, 20, 36)
    assert model.encode(x).shape == (5, 12)
    assert model(x).shape == (5, 20, 36)
    assert model.decoder(torch.randn(3, 12)).shape == (3, 20, 36)


def test_widths_follow_the_authors() -> None:
    model = LSTMAutoencoder(AutoencoderConfig(embedding=16))
    assert (model.encoder.lstm.input_size, model.encoder.lstm.hidden_size) == (36, 16)
    assert isinstance(model.encoder.bottleneck, nn.Linear)
    assert (model.encoder.bottleneck.in_features, model.encoder.bottleneck.out_features) == (
        16, 16)
    assert (model.decoder.lstm.input_size, model.decoder.lstm.hidden_size) == (16, 32)  # E→2E
    assert (model.decoder.output.in_features, model.decoder.output.out_features) == (32, 36)
    wide = LSTMAutoencoder(AutoencoderConfig(embedding=16, decoder_width=3))
    assert wide.decoder.lstm.hidden_size == 48


def test_encoding_is_the_final_hidden_state_of_the_top_layer() -> None:
    torch.manual_seed(0)
    model = LSTMAutoencoder(AutoencoderConfig(embedding=6, layers=2, linear_bottleneck=False))
    x = torch.randn(4, 20, 36)
    top_layer_outputs, _ = model.encoder.lstm(x)
    torch.testing.assert_close(model.encode(x), top_layer_outputs[:, -1, :])
    # The bottleneck variant applies its linear layer to that same state.
    with_linear = LSTMAutoencoder(AutoencoderConfig(embedding=6, layers=2))
    with_linear.encoder.lstm.load_state_dict(model.encoder.lstm.state_dict())
    torch.testing.assert_close(with_linear.encode(x),
                               with_linear.encoder.bottleneck(top_layer_outputs[:, -1, :]))


def test_encoding_depends_on_the_whole_window_and_order() -> None:
    torch.manual_seed(1)
    model = LSTMAutoencoder(AutoencoderConfig(embedding=6))
    x = torch.randn(2, 20, 36)
    changed_early_step = x.clone()
    changed_early_step[:, 12] += 1.0  # 8 steps before the end: a random LSTM still remembers
    difference = (model.encode(x) - model.encode(changed_early_step)).abs().max()
    assert difference > 1e-4
    assert not torch.allclose(model.encode(x), model.encode(x.flip(1)))


def test_decoder_sees_the_encoding_at_every_step() -> None:
    torch.manual_seed(2)
    model = LSTMAutoencoder(AutoencoderConfig(embedding=4, seq_len=5, n_features=3))
    z = torch.randn(1, 4)
    repeated = z.unsqueeze(1).repeat(1, 5, 1)
    steps, _ = model.decoder.lstm(repeated)
    torch.testing.assert_close(model.decoder(z), model.decoder.output(steps))


def test_wrong_shapes_are_refused() -> None:
    model = LSTMAutoencoder(AutoencoderConfig(embedding=4))
    with pytest.raises(ValueError, match=r"\(N, 20, 36\), got \(2, 20, 35\)"):
        model.encode(torch.zeros(2, 20, 35))
    with pytest.raises(ValueError, match=r"\(N, 4\), got \(2, 5\)"):
        model.decoder(torch.zeros(2, 5))
