"""Object-detector baseline (paper Table 2): one 1-class Faster R-CNN per task, trained on its preferred objects.

The detector finds a task's preferred objects directly in the pixels; its boxes and confidences are the
task predictions. The offline default backbone is MobileNetV2 with torchvision's ImageNet weights
(``MobileNet_V2_Weights.IMAGENET1K_V1``, placed by ``cocotasks setup-weights``) on small images, so it
trains on a CPU. On a GPU use the paper-sized setting, e.g.
``TaskDetector(backbone_weights="ResNet101_Weights.IMAGENET1K_V2", min_size=800, max_size=1333,
iterations=20000, batch_size=4, device="cuda")`` (a ResNet-FPN backbone; its weights file must be in
torch's hub cache, nothing is downloaded).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import torch
from torch import nn
from torchvision.models import mobilenet_v2
from torchvision.models.detection import FasterRCNN
from torchvision.models.detection.anchor_utils import AnchorGenerator
from torchvision.models.detection.backbone_utils import resnet_fpn_backbone
from torchvision.models.detection.faster_rcnn import FastRCNNPredictor, TwoMLPHead
from torchvision.ops import FrozenBatchNorm2d, MultiScaleRoIAlign
from tqdm.auto import tqdm

from cocotasks.estimator import TaskEstimator
from cocotasks.io.errors import CocoTasksError, input_error
from cocotasks.split import SplitData
from cocotasks.weights import DEFAULT_WEIGHTS, architecture_of, require_weights_file, weights_named

# the paper's detector row (§5): ResNet-101 Faster R-CNN at 800 px, learning rate lowered to 1e-4
PAPER_DETECTOR = {"backbone_weights": "ResNet101_Weights.IMAGENET1K_V2", "min_size": 800, "max_size": 1333,
                  "learning_rate": 1e-4}
MOBILENET_BLOCKS = 14  # MobileNetV2's blocks up to stride 16 (96 channels): small objects keep a few cells
MOBILENET_CHANNELS = 128  # those features are mapped to this many channels before the heads
MOBILENET_HEAD_SIZE = 256
MIN_BOX_SIDE = 1.0  # pixels; thinner ground-truth boxes cannot be regressed and are left out of training


@dataclass(frozen=True)
class DetectorImage:
    """One image of a task for the detector: where it is and its preferred boxes (x1, y1, x2, y2)."""

    image_id: int
    path: Path
    boxes: np.ndarray


def detector_images(data: SplitData) -> dict[int, list[DetectorImage]]:
    """Per task of ``data``, the images in the task's list with the boxes of their preferred objects."""
    if data.image_paths is None:
        raise CocoTasksError("the object detector needs the images: load the split with an images directory")
    offsets = data.offsets
    out: dict[int, list[DetectorImage]] = {}
    for k, task in enumerate(data.tasks):
        items = []
        for i in np.flatnonzero(data.member[offsets[:-1], k]):
            rows = np.arange(offsets[i], offsets[i + 1])
            w, h = data.boxes_xywh[rows, 2], data.boxes_xywh[rows, 3]
            rows = rows[(data.labels[rows, k] > 0.5) & (w >= MIN_BOX_SIDE) & (h >= MIN_BOX_SIDE)]
            xywh = data.boxes_xywh[rows]
            boxes = np.concatenate([xywh[:, :2], xywh[:, :2] + xywh[:, 2:]], axis=1).astype(np.float32)
            items.append(DetectorImage(int(data.image_ids[i]), data.image_paths[i], boxes))
        out[task] = items
    return out


def build_detector(backbone_weights: str = DEFAULT_WEIGHTS, pretrained: bool = True,
                   min_size: int = 320, max_size: int = 512, score_threshold: float = 0.02,
                   detections_per_image: int = 128, trainable_layers: int = 5, proposals: int = 300,
                   rois_per_image: int = 64) -> FasterRCNN:
    """A 1-class Faster R-CNN whose backbone is named by its torchvision ImageNet weights.

    ``pretrained=False`` builds the same network with random weights (for tests without the weights file).
    ``trainable_layers`` counts the backbone stages trained (MobileNetV2: last blocks; ResNet: last stages);
    ``proposals`` (RPN boxes kept per image) and ``rois_per_image`` (sampled for the box head in training)
    are small for CPU speed; torchvision's defaults are 2000/1000 and 512.
    """
    named = weights_named(backbone_weights)
    architecture = architecture_of(named)
    if pretrained:
        require_weights_file(named)
    weights = named if pretrained else None
    preprocess = named.transforms()
    common = {"min_size": min_size, "max_size": max_size, "image_mean": preprocess.mean,
              "image_std": preprocess.std,
              "box_score_thresh": score_threshold, "box_detections_per_img": detections_per_image,
              "rpn_post_nms_top_n_train": proposals, "rpn_post_nms_top_n_test": proposals,
              "box_batch_size_per_image": rois_per_image}
    if architecture.family == "resnet":
        backbone = resnet_fpn_backbone(backbone_name=architecture.name, weights=weights,
                                       trainable_layers=trainable_layers)
        return FasterRCNN(backbone, num_classes=2, **common)
    features = mobilenet_v2(weights=weights, norm_layer=FrozenBatchNorm2d).features[:MOBILENET_BLOCKS]
    for block in features[: max(len(features) - trainable_layers, 0)]:
        block.requires_grad_(False)
    reduce = nn.Conv2d(features[-1].out_channels, MOBILENET_CHANNELS, 1)
    backbone = nn.Sequential(features, reduce, nn.ReLU())
    backbone.out_channels = MOBILENET_CHANNELS
    anchors = AnchorGenerator(sizes=((16, 32, 64, 128),), aspect_ratios=((0.5, 1.0, 2.0),))
    pool = MultiScaleRoIAlign(featmap_names=["0"], output_size=7, sampling_ratio=2)
    head = TwoMLPHead(MOBILENET_CHANNELS * 7 * 7, MOBILENET_HEAD_SIZE)
    return FasterRCNN(backbone, rpn_anchor_generator=anchors, box_roi_pool=pool, box_head=head,
                      box_predictor=FastRCNNPredictor(MOBILENET_HEAD_SIZE, 2), **common)


def load_image(path: Path) -> torch.Tensor:
    """An image file as a float RGB tensor (3, H, W) in [0, 1]."""
    bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if bgr is None:
        raise input_error(path, None, "not a readable image")
    rgb = cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
    return torch.from_numpy(np.ascontiguousarray(rgb)).permute(2, 0, 1).float().div_(255.0)


class TaskDetector(TaskEstimator):
    """One 1-class detector per task; ``predict_results`` gives per-task COCO results with ``category_id: 1``.

    Hyperparameters only in ``__init__``; ``fit`` stores each task's trained weights in ``state_dicts_``.
    """

    def __init__(self, backbone_weights: str = DEFAULT_WEIGHTS, pretrained: bool = True,
                 iterations: int = 150, batch_size: int = 2, learning_rate: float = 0.02,
                 min_size: int = 320, max_size: int = 512, trainable_layers: int = 5,
                 score_threshold: float = 0.02, detections_per_image: int = 128,
                 device: str = "cpu", seed: int = 0, progress: bool = True) -> None:
        self.backbone_weights = backbone_weights
        self.pretrained = pretrained
        self.iterations = iterations
        self.batch_size = batch_size
        self.learning_rate = learning_rate
        self.min_size = min_size
        self.max_size = max_size
        self.trainable_layers = trainable_layers
        self.score_threshold = score_threshold
        self.detections_per_image = detections_per_image
        self.device = device
        self.seed = seed
        self.progress = progress

    def _build(self, pretrained: bool) -> FasterRCNN:
        return build_detector(self.backbone_weights, pretrained, self.min_size, self.max_size,
                              self.score_threshold, self.detections_per_image, self.trainable_layers)

    def fit(self, train: SplitData) -> TaskDetector:
        """Train one detector per task on that task's train images (images without preferred objects too).

        ``train`` must be loaded with its images (``load_split(..., images_dir=...)``).
        """
        self.tasks_ = train.tasks
        self.state_dicts_: dict[int, dict[str, torch.Tensor]] = {}
        self.losses_: dict[int, list[float]] = {}
        for task, images in detector_images(train).items():
            if not images:
                raise CocoTasksError(f"task {task}: no train images for the detector")
            torch.manual_seed(self.seed * 1000 + task)
            model, losses = self._train_one(task, images, np.random.default_rng([self.seed, task]))
            self.state_dicts_[task] = {k: v.detach().cpu() for k, v in model.state_dict().items()}
            self.losses_[task] = losses
        return self

    def _train_one(self, task: int, images: list[DetectorImage],
                   rng: np.random.Generator) -> tuple[FasterRCNN, list[float]]:
        model = self._build(self.pretrained).to(self.device).train()
        params = [p for p in model.parameters() if p.requires_grad]
        optimiser = torch.optim.SGD(params, lr=self.learning_rate, momentum=0.9, weight_decay=1e-4)
        warmup = max(1, min(50, self.iterations // 5))
        schedule = torch.optim.lr_scheduler.LambdaLR(optimiser, lambda i: min(1.0, (i + 1) / warmup))
        losses = []
        for _ in tqdm(range(self.iterations), desc=f"detector task {task}", disable=not self.progress, leave=False):
            batch = [images[i] for i in rng.integers(0, len(images), self.batch_size)]
            tensors = [load_image(item.path).to(self.device) for item in batch]
            targets = [{"boxes": torch.from_numpy(item.boxes).to(self.device),
                        "labels": torch.ones(len(item.boxes), dtype=torch.int64, device=self.device)}
                       for item in batch]
            loss = sum(model(tensors, targets).values())
            optimiser.zero_grad()
            loss.backward()
            nn.utils.clip_grad_norm_(params, 10.0)
            optimiser.step()
            schedule.step()
            losses.append(float(loss.detach()))
        return model, losses

    @torch.no_grad()
    def predict_results(self, test: SplitData) -> dict[int, list[dict]]:
        """Per task, the detector's boxes on the task's test images as COCO results (score = confidence)."""
        out: dict[int, list[dict]] = {}
        for task, images in detector_images(test).items():
            if task not in self.state_dicts_:
                raise CocoTasksError(f"task {task}: the detector was not trained for it")
            model = self._build(pretrained=False)  # the trained weights replace every parameter
            model.load_state_dict(self.state_dicts_[task])
            model.to(self.device).eval()
            results = []
            for item in tqdm(images, desc=f"detect task {task}", disable=not self.progress, leave=False):
                found = model([load_image(item.path).to(self.device)])[0]
                for (x1, y1, x2, y2), score in zip(found["boxes"].tolist(), found["scores"].tolist(), strict=True):
                    results.append({"image_id": item.image_id, "category_id": 1,
                                    "bbox": [x1, y1, x2 - x1, y2 - y1], "score": score})
            out[task] = results
        return out
