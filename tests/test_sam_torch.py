"""The segment_anything path for official checkpoints, on a tiny randomly initialised SAM.

No official weights exist here, so the API is exercised with a small Sam built from
segment_anything's own modules (same prompt encoder and mask decoder, a one-block image
encoder) and checkpoint loading with files this test writes.
"""

from functools import partial

import numpy as np
import pytest
import segment_anything  # noqa: F401  at collection, before any test opens MuJoCo's EGL context (see sam/masks.py)
import torch

from ovgrasp_studio.errors import InvalidInputError, NotFoundError
from ovgrasp_studio.grounding.sam import SamBackend, segment_everything
from ovgrasp_studio.grounding.sam.torch_backend import TorchSamBackend, guess_model_type, load_state_dict


def _tiny_sam():
    from segment_anything.modeling import ImageEncoderViT, MaskDecoder, PromptEncoder, Sam, TwoWayTransformer

    torch.manual_seed(0)
    encoder = ImageEncoderViT(depth=1, embed_dim=32, img_size=1024, patch_size=16, num_heads=1, out_chans=256,
                              norm_layer=partial(torch.nn.LayerNorm, eps=1e-6), window_size=0, global_attn_indexes=())
    prompt = PromptEncoder(embed_dim=256, image_embedding_size=(64, 64), input_image_size=(1024, 1024), mask_in_chans=16)
    decoder = MaskDecoder(num_multimask_outputs=3, transformer_dim=256, iou_head_depth=3, iou_head_hidden_dim=256,
                          transformer=TwoWayTransformer(depth=2, embedding_dim=256, mlp_dim=2048, num_heads=8))
    return Sam(encoder, prompt, decoder, pixel_mean=[123.675, 116.28, 103.53], pixel_std=[58.395, 57.12, 57.375])


@pytest.fixture(scope="module")
def tiny():
    backend = TorchSamBackend(_tiny_sam(), name="tiny")
    backend.set_image(np.random.default_rng(0).integers(0, 255, (60, 80, 3), dtype=np.uint8))
    return backend


@pytest.mark.slow
def test_torch_backend_api(tiny):
    assert isinstance(tiny, SamBackend) and tiny.image_hw == (60, 80)
    low, iou = tiny.predict_low_res(np.array([[[10, 20]], [[30, 40]]], np.float32), np.ones((2, 1)))
    assert low.shape == (2, 4, 256, 256) and iou.shape == (2, 4)
    logits, iou3 = tiny.predict_logits(np.array([[[10, 20]]], np.float32), np.ones((1, 1)), multimask=True)
    assert logits.shape == (1, 3, 60, 80) and iou3.shape == (1, 3)
    masks, scores = tiny.predict([[10, 20], [50, 30]], [1, 0])
    assert masks.shape == (1, 60, 80) and masks.dtype == bool
    # batching does not change a prompt's result
    solo, _ = tiny.predict_low_res(np.array([[[30, 40]]], np.float32), np.ones((1, 1)))
    assert np.allclose(solo[0], low[1], atol=1e-4)
    # a window of the embedding: its own tokens, the same prompt coordinates
    win, win_iou = tiny.predict_low_res(np.array([[[30, 40]]], np.float32), np.ones((1, 1)), (2, 3, 12, 8))
    assert win.shape == (1, 4, 20, 40) and np.isfinite(win).all() and win_iou.shape == (1, 4)
    with pytest.raises(InvalidInputError, match="decoder window"):
        tiny.predict_low_res(np.array([[[30, 40]]], np.float32), np.ones((1, 1)), (0, 0, 70, 8))


def test_torch_backend_decodes_a_box_as_segment_anything_does(tiny):
    """Corner points with labels 2 and 3 reach SAM's prompt encoder as its own box prompt: the
    low-res logits (before either side resamples them to the image) match SamPredictor's."""
    low, iou = tiny.predict_low_res(np.array([[[10, 5], [60, 40]]], np.float32), np.array([[2, 3]], np.float32))
    _, ref_iou, ref_low = tiny.predictor.predict(box=np.array([10, 5, 60, 40]), multimask_output=False)
    assert np.allclose(low[0, 0], ref_low[0], atol=1e-4) and np.allclose(iou[0, 0], ref_iou[0], atol=1e-5)
    low, _ = tiny.predict_low_res(np.array([[[30, 20], [10, 5], [60, 40]]], np.float32),
                                  np.array([[1, 2, 3]], np.float32))
    _, _, ref_low = tiny.predictor.predict(point_coords=np.array([[30, 20]]), point_labels=np.array([1]),
                                           box=np.array([10, 5, 60, 40]), multimask_output=False)
    assert np.allclose(low[0, 0], ref_low[0], atol=1e-4)
    with pytest.raises(InvalidInputError, match="every prompt has a box or none"):
        tiny.predict_low_res(np.array([[[10, 5], [60, 40]], [[3, 3], [4, 4]]], np.float32),
                             np.array([[2, 3], [1, 1]], np.float32))


def test_torch_backend_runs_the_automatic_mode(tiny):
    img = np.random.default_rng(0).integers(0, 255, (60, 80, 3), dtype=np.uint8)
    found = segment_everything(tiny, img, points_per_side=2, pred_iou_thresh=0.0, stability_thresh=0.0)
    assert found.masks.shape[1:] == (60, 80) and len(found) >= 1


@pytest.mark.parametrize("suffix", [".pth", ".safetensors"])
def test_state_dict_round_trip_without_pickle(tmp_path, suffix):
    model = _tiny_sam()
    state = {k: v.contiguous() for k, v in model.state_dict().items()}
    path = tmp_path / f"tiny{suffix}"
    if suffix == ".pth":
        torch.save(state, path)
    else:
        from safetensors.torch import save_file
        save_file(state, str(path))
    loaded = load_state_dict(path)
    assert loaded.keys() == state.keys() and all(torch.equal(loaded[k], state[k]) for k in state)


def test_checkpoint_errors(tmp_path):
    with pytest.raises(NotFoundError, match="not found"):
        TorchSamBackend.from_checkpoint(tmp_path / "missing.pth", "vit_b")
    junk = tmp_path / "junk.pth"
    junk.write_bytes(b"this is not a checkpoint")
    with pytest.raises(InvalidInputError, match="could not read"):
        load_state_dict(junk)
    with pytest.raises(InvalidInputError, match="unknown SAM model type"):
        TorchSamBackend.from_checkpoint(junk, "vit_x")
    assert guess_model_type({f"image_encoder.blocks.{i}.norm1.weight": 0 for i in range(24)}) == "vit_l"


@pytest.mark.slow
def test_checkpoint_of_another_model_type_is_named(tmp_path):
    """A vit_l-shaped file handed in as vit_b: the error says so (builds a random vit_b, ~90 M params)."""
    fake = {f"image_encoder.blocks.{i}.norm1.weight": torch.zeros(1024) for i in range(24)}
    path = tmp_path / "vit_l_like.pth"
    torch.save(fake, path)
    with pytest.raises(InvalidInputError) as err:
        TorchSamBackend.from_checkpoint(path, "vit_b")
    assert "does not fit SAM vit_b" in err.value.message and "looks like a vit_l" in err.value.message
    assert "vit_l" in err.value.hint
