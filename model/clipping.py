"""The authors' gradient clip for steps of many images: each image's gradient clipped on its own.

The authors train one image per step and clip its gradient norm at 15. A step of n images whose
losses are summed has the sum of their gradients; clipping that sum at 15 × n (``clip = "step"``,
the default) bounds the images' mean gradient norm, so one image may pass a norm far above 15 when
the others are small. ``clip = "per-image"`` computes each image's gradient separately (one
forward and backward pass per image), clips it at 15, and adds (or averages) the clipped gradients:
exactly the authors' update for one image per step, summed. It costs about one small pass per image
instead of one batched pass per step (``benchmarks/bench_protocol.py --variants clip`` measures it).
"""

from __future__ import annotations

from collections.abc import Callable

import torch
from torch import nn

from cocotasks.model.data import Batch


def image_batches(batch: Batch) -> list[Batch]:
    """The step's images, each as a batch of one image (segments are sorted; ``image_phi`` one row per image);
    one device-to-host copy."""
    ends = torch.cumsum(torch.bincount(batch.segments, minlength=batch.n_images), 0).tolist()
    images = []
    for image, (start, stop) in enumerate(zip([0, *ends[:-1]], ends, strict=True)):
        cut = {k: v[start:stop] if isinstance(v, torch.Tensor) else v for k, v in batch.__dict__.items()}
        cut.update(segments=torch.zeros(stop - start, dtype=batch.segments.dtype, device=batch.segments.device),
                   n_images=1, image_phi=None if batch.image_phi is None else batch.image_phi[image:image + 1])
        images.append(Batch(**cut))
    return images


def per_image_clipped_backward(module: nn.Module, batch: Batch, image_loss: Callable[[Batch], torch.Tensor],
                               clip_norm: float, reduction: str) -> torch.Tensor:
    """Set ``.grad`` to the sum (``"sum"``) or mean of the images' gradients, each clipped at ``clip_norm``.

    ``image_loss(one_image_batch)`` is the loss of one image; returns the step's loss (sum or mean).
    The clip factors stay on the device, so a GPU step waits for the host once, not once per image.
    """
    params = [p for p in module.parameters() if p.requires_grad]
    total = [torch.zeros_like(p) for p in params]
    value = torch.zeros((), device=batch.segments.device)
    for one in image_batches(batch):
        loss = image_loss(one)
        grads = torch.autograd.grad(loss, params, allow_unused=True)
        grads = [torch.zeros_like(p) if g is None else g for g, p in zip(grads, params, strict=True)]
        scale = torch.clamp(clip_norm / (nn.utils.get_total_norm(grads) + 1e-6), max=1.0)  # clip_grad_norm_'s
        for acc, grad in zip(total, grads, strict=True):
            acc.add_(grad * scale)
        value = value + loss.detach()
    divisor = 1.0 if reduction == "sum" else float(batch.n_images)
    for p, acc in zip(params, total, strict=True):
        p.grad = acc / divisor
    return value / divisor
