"""GroundingDinoSamSegmenter on tiny randomly initialised Grounding DINO and SAM (offline, no weights).

These check the plumbing (prompt, box choice, mask choice, shapes, errors), not segmentation quality.
"""
import subprocess
import sys

import numpy as np
import pytest

from mt3.errors import ConfigError, InvalidObservation, SegmentationFailed
from mt3.perception.segmentation import SEGMENTERS, Segmenter

torch = pytest.importorskip("torch")
transformers = pytest.importorskip("transformers")

from mt3.perception.open_vocab import GroundingDinoSamSegmenter  # noqa: E402
from mt3.robot.protocol import Observation  # noqa: E402

H, W = 37, 50  # odd, non-square: the mask must come back at exactly this size
VOCAB = ["[PAD]", "[UNK]", "[CLS]", "[SEP]", "[MASK]", ".", "mug", "drawer", "the"]


class Spy:
    """Wraps a processor or model and records the keyword arguments of each call."""

    def __init__(self, inner):
        self.inner, self.calls = inner, []

    def __call__(self, *args, **kwargs):
        self.calls.append(kwargs)
        return self.inner(*args, **kwargs)

    def __getattr__(self, name):
        return getattr(self.inner, name)


@pytest.fixture(scope="module")
def tiny_parts(tmp_path_factory, torch_one_thread):
    """Tiny random Grounding DINO (Swin + BERT) and SAM, with processors built from local files only."""
    torch.manual_seed(0)
    vocab = tmp_path_factory.mktemp("tok") / "vocab.txt"
    vocab.write_text("\n".join(VOCAB) + "\n")
    tokenizer = transformers.BertTokenizer(str(vocab))
    backbone = transformers.SwinConfig(image_size=64, patch_size=4, embed_dim=8, depths=[1, 1, 1], num_heads=[1, 1, 1],
                                       window_size=2, out_features=["stage1", "stage2", "stage3"])
    text = transformers.BertConfig(vocab_size=len(VOCAB), hidden_size=16, num_hidden_layers=1, num_attention_heads=2,
                                   intermediate_size=32, max_position_embeddings=32)
    det_config = transformers.GroundingDinoConfig(
        backbone_config=backbone, text_config=text, num_queries=10, encoder_layers=1, decoder_layers=2,
        encoder_ffn_dim=32, decoder_ffn_dim=32, encoder_attention_heads=2, decoder_attention_heads=2,
        d_model=32, num_feature_levels=4, encoder_n_points=2, decoder_n_points=2, max_text_len=16)
    detector = transformers.GroundingDinoForObjectDetection(det_config).eval()
    det_images = transformers.GroundingDinoImageProcessorPil(size={"shortest_edge": 64, "longest_edge": 96})
    detector_processor = transformers.GroundingDinoProcessor(image_processor=det_images, tokenizer=tokenizer)
    sam_config = transformers.SamConfig(
        vision_config=dict(hidden_size=16, output_channels=8, num_hidden_layers=2, num_attention_heads=2,
                           image_size=64, patch_size=8, window_size=2, global_attn_indexes=[1], num_pos_feats=4,
                           mlp_dim=32),
        prompt_encoder_config=dict(hidden_size=8, image_size=64, patch_size=8, mask_input_channels=4),
        mask_decoder_config=dict(hidden_size=8, mlp_dim=16, num_hidden_layers=1, num_attention_heads=2,
                                 iou_head_hidden_dim=8))
    sam = transformers.SamModel(sam_config).eval()
    with torch.no_grad():  # make the 2nd of SAM's 3 candidates the confident one, so choosing it is a real test
        sam.mask_decoder.iou_prediction_head.proj_out.bias[2] += 5.0  # output 0 is the single-mask slot
    sam_processor = transformers.SamProcessor(transformers.SamImageProcessorPil(
        size={"longest_edge": 64}, pad_size={"height": 64, "width": 64},
        mask_size={"longest_edge": 16}, mask_pad_size={"height": 16, "width": 16}))
    return dict(detector=detector, detector_processor=detector_processor, sam=sam, sam_processor=sam_processor)


def observation(rgb=None):
    if rgb is None:
        rgb = np.random.default_rng(0).integers(0, 256, (H, W, 3), dtype=np.uint8)
    return Observation(rgb=rgb, depth=np.ones(rgb.shape[:2], np.float32), K=np.eye(3), T_world_cam=np.eye(4),
                       T_world_ee=np.eye(4))


def test_mask_has_image_shape_and_comes_from_best_box_and_best_iou(tiny_parts):
    det_proc, sam_proc = Spy(tiny_parts["detector_processor"]), Spy(tiny_parts["sam_processor"])
    sam = Spy(tiny_parts["sam"])
    seg = GroundingDinoSamSegmenter(box_threshold=0.0, text_threshold=0.0, min_pixels=1,
                                    **{**tiny_parts, "detector_processor": det_proc, "sam_processor": sam_proc,
                                       "sam": sam})
    assert isinstance(seg, Segmenter)
    obs = observation()
    mask = seg.segment(obs, "The Mug ")
    assert mask.shape == (H, W) and mask.dtype == bool
    assert det_proc.calls[0]["text"] == "mug."  # normalised noun in Grounding DINO's format

    # SAM was prompted with the detector's top-scoring box, clipped to the image.
    with torch.inference_mode():
        inputs = tiny_parts["detector_processor"](images=obs.rgb, text="mug.", return_tensors="pt")
        found = tiny_parts["detector_processor"].post_process_grounded_object_detection(
            tiny_parts["detector"](**inputs), inputs["input_ids"], threshold=0.0, text_threshold=0.0,
            target_sizes=[(H, W)])[0]
    best_box = np.clip(found["boxes"][found["scores"].argmax()].numpy(), 0, [W, H, W, H])
    np.testing.assert_allclose(sam_proc.calls[0]["input_boxes"][0][0], best_box, atol=1e-4)

    # The returned mask is SAM's candidate with the highest predicted IoU.
    with torch.inference_mode():
        sam_in = tiny_parts["sam_processor"](images=obs.rgb, input_boxes=[[best_box.tolist()]], return_tensors="pt")
        out = tiny_parts["sam"](pixel_values=sam_in["pixel_values"], input_boxes=sam_in["input_boxes"],
                                multimask_output=True)
    candidates = tiny_parts["sam_processor"].post_process_masks(
        out.pred_masks, sam_in["original_sizes"], sam_in["reshaped_input_sizes"])[0][0]
    assert int(out.iou_scores[0, 0].argmax()) == 1
    np.testing.assert_array_equal(mask, candidates[1].numpy())
    assert (mask != candidates[0].numpy()).any() and (mask != candidates[2].numpy()).any()
    np.testing.assert_array_equal(seg.segment(obs, "mug"), mask)  # deterministic


def test_no_box_above_threshold_raises(tiny_parts):
    seg = GroundingDinoSamSegmenter(box_threshold=1.5, **tiny_parts)  # sigmoid scores never exceed 1
    with pytest.raises(SegmentationFailed, match="no 'mug' scoring above box_threshold=1.5"):
        seg.segment(observation(), "mug")


def test_too_small_mask_raises(tiny_parts):
    seg = GroundingDinoSamSegmenter(box_threshold=0.0, text_threshold=0.0, min_pixels=H * W + 1, **tiny_parts)
    with pytest.raises(SegmentationFailed, match="min_pixels"):
        seg.segment(observation(), "drawer")


@pytest.mark.parametrize("rgb", [np.zeros((H, W, 3), np.float32), np.zeros((H, W), np.uint8),
                                 np.zeros((H, W, 4), np.uint8)])
def test_bad_rgb_raises_before_any_model_loads(rgb):
    seg = GroundingDinoSamSegmenter(detector_id="nobody/missing", sam_id="nobody/missing", local_files_only=True)
    with pytest.raises(InvalidObservation, match=r"rgb must be \(H, W, 3\) uint8"):
        seg.segment(observation(rgb), "mug")
    assert seg.detector is None and seg.sam is None


def test_depth_not_registered_to_rgb_raises():
    obs = observation()
    obs.depth = np.ones((H + 1, W), np.float32)
    with pytest.raises(InvalidObservation, match="depth has shape"):
        GroundingDinoSamSegmenter(local_files_only=True).segment(obs, "mug")


def test_empty_object_name_and_bad_settings_raise():
    seg = GroundingDinoSamSegmenter(local_files_only=True)
    for name in ("", "  ", ".", " . "):
        with pytest.raises(ConfigError, match="non-empty noun"):
            seg.segment(observation(), name)
    with pytest.raises(ConfigError, match="min_pixels"):
        GroundingDinoSamSegmenter(min_pixels=0)
    with pytest.raises(ConfigError, match="box_threshold"):
        GroundingDinoSamSegmenter(box_threshold=-0.1)


def test_missing_model_gives_config_error_naming_id(monkeypatch, tiny_parts):
    monkeypatch.setenv("HF_HUB_OFFLINE", "1")
    seg = GroundingDinoSamSegmenter(detector_id="mt3-tests/no-such-detector", local_files_only=True)
    with pytest.raises(ConfigError, match="mt3-tests/no-such-detector") as info:
        seg.segment(observation(), "mug")
    assert "hf download mt3-tests/no-such-detector" in str(info.value)
    assert isinstance(info.value.__cause__, OSError)
    # A detector given as objects still loads a missing SAM by id, with the same kind of error.
    parts = {k: tiny_parts[k] for k in ("detector", "detector_processor")}
    seg = GroundingDinoSamSegmenter(sam_id="mt3-tests/no-such-sam", local_files_only=True, **parts)
    with pytest.raises(ConfigError, match="sam 'mt3-tests/no-such-sam'"):
        seg.segment(observation(), "mug")


def test_missing_transformers_says_which_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "transformers", None)  # `import transformers` now raises ImportError
    with pytest.raises(ConfigError, match=r"mt3\[open-vocab\]"):
        GroundingDinoSamSegmenter().segment(observation(), "mug")


def test_registry_builds_lazily_without_importing_transformers():
    seg = SEGMENTERS["grounding-dino-sam"](box_threshold=0.5, min_pixels=5)
    assert isinstance(seg, GroundingDinoSamSegmenter) and isinstance(seg, Segmenter)
    assert (seg.box_threshold, seg.min_pixels, seg.detector) == (0.5, 5, None)  # nothing loaded yet
    code = ("import sys; from mt3.perception.segmentation import SEGMENTERS; "
            "SEGMENTERS['grounding-dino-sam'](); print('transformers' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=True)
    assert out.stdout.strip() == "False"
