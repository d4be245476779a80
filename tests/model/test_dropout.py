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


def test_mask_keeps_exactly_the_bytes_at_or_above_the_threshold():
    torch.manual_seed(5)
    mask = ByteDropout(0.25).mask((64, 40), torch.zeros(1))
    torch.manual_seed(5)
    words = torch.randint(-(2**63), 2**63 - 1, (64 * 40 // 8,), dtype=torch.int64)
    levels = words.view(torch.uint8).view(64, 40)
    assert torch.equal(mask != 0, levels >= 64) and {0, 63, 64, 255} <= set(levels.flatten().tolist())
    assert torch.equal(mask[mask != 0], torch.full_like(mask[mask != 0], 4 / 3))
    assert ByteDropout(0.25).eval().mask((3, 3), torch.zeros(1)) is None
