import pytest
import torch

from cocotasks.model.dropout import ByteDropout


def test_drops_the_right_share_and_keeps_the_mean():
    torch.manual_seed(0)
    layer = ByteDropout(0.25).train()
    out = layer(torch.ones(400, 2048))
    assert (out == 0).float().mean().item() == pytest.approx(0.25, abs=0.005)
    assert out.mean().item() == pytest.approx(1.0, abs=0.01)
    assert torch.unique(out).tolist() == pytest.approx([0.0, 4 / 3])


def test_identity_in_eval_and_deterministic_for_a_seed():
    x = torch.randn(7, 33)
    assert torch.equal(ByteDropout(0.25).eval()(x), x)
    torch.manual_seed(3)
    first = ByteDropout(0.25)(x)
    torch.manual_seed(3)
    assert torch.equal(ByteDropout(0.25)(x), first)


def test_other_rates_fall_back_and_gradients_flow():
    torch.manual_seed(0)
    x = torch.ones(1000, 100, requires_grad=True)
    out = ByteDropout(0.3)(x)
    assert (out == 0).float().mean().item() == pytest.approx(0.3, abs=0.01)
    out.sum().backward()
    assert torch.equal(x.grad == 0, out == 0)
    with pytest.raises(ValueError):
        ByteDropout(1.0)
