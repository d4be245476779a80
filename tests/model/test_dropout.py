import numpy as np
import pytest
import torch

from cocotasks.model.dropout import BitDropout, at_least, lowest_terms


def test_drops_the_right_share_and_keeps_the_mean():
    torch.manual_seed(0)
    layer = BitDropout(0.25).train()
    out = layer(torch.ones(400, 2048))
    assert (out == 0).float().mean().item() == pytest.approx(0.25, abs=0.005)
    assert out.mean().item() == pytest.approx(1.0, abs=0.01)
    assert torch.unique(out).tolist() == pytest.approx([0.0, 4 / 3])


def test_identity_in_eval_and_deterministic_for_a_seed():
    x = torch.randn(7, 33)
    assert torch.equal(BitDropout(0.25).eval()(x), x)
    torch.manual_seed(3)
    first = BitDropout(0.25)(x)
    torch.manual_seed(3)
    assert torch.equal(BitDropout(0.25)(x), first)


def test_other_rates_fall_back_and_gradients_flow():
    torch.manual_seed(0)
    x = torch.ones(1000, 100, requires_grad=True)
    out = BitDropout(0.3)(x)
    assert (out == 0).float().mean().item() == pytest.approx(0.3, abs=0.01)
    out.sum().backward()
    assert torch.equal(x.grad == 0, out == 0)
    with pytest.raises(ValueError):
        BitDropout(1.0)


def test_rates_in_lowest_terms():
    assert lowest_terms(0.25) == (1, 2)
    assert lowest_terms(0.375) == (3, 3)
    assert lowest_terms(0.5) == (1, 1)
    assert lowest_terms(255 / 256) == (255, 8)
    assert lowest_terms(0.3) is None


def test_bit_planes_compare_every_three_bit_number():
    # bit v of plane i is bit i of the number v, for v = 0..7: one word holds every 3-bit number
    planes = np.array([[sum(((v >> i) & 1) << v for v in range(8))] for i in range(3)], dtype=np.int64)
    for k in range(1, 8):
        expected = sum(1 << v for v in range(k, 8))
        assert int(at_least(planes, k)[0]) & 0xFF == expected, k


def test_mask_keeps_exactly_the_elements_whose_bits_reach_k():
    torch.manual_seed(5)
    mask = BitDropout(0.375).mask((64, 40), torch.zeros(1))  # 3 / 2^3: keep when 3 bits read >= 3
    torch.manual_seed(5)
    planes = torch.empty((3, 40), dtype=torch.int64).random_(-(2**63), None).tolist()
    values = [sum(((planes[i][j // 64] >> (j % 64)) & 1) << i for i in range(3)) for j in range(64 * 40)]
    assert torch.equal((mask != 0).flatten(), torch.tensor(values) >= 3) and set(values) == set(range(8))
    assert torch.equal(mask[mask != 0], torch.full_like(mask[mask != 0], 1 / 0.625))
    assert BitDropout(0.25).eval().mask((3, 3), torch.zeros(1)) is None
