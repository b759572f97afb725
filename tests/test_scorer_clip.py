"""open_clip CLIP backend: random init, save/load round trip, errors for missing weights."""

import json
import os

import numpy as np
import pytest

from ovgrasp_studio.errors import InvalidInputError, NotFoundError

TINY = {"embed_dim": 32,
        "vision_cfg": {"image_size": 32, "layers": 2, "width": 64, "patch_size": 8},
        "text_cfg": {"context_length": 77, "vocab_size": 49408, "width": 64, "heads": 2, "layers": 2}}


@pytest.fixture(scope="module")
def tiny_model_name(tmp_path_factory):
    """A small ViT CLIP registered with open_clip, so tests exercise the real factory quickly."""
    from ovgrasp_studio.grounding.scorer.clip_backend import import_open_clip

    folder = tmp_path_factory.mktemp("clip_configs")
    (folder / "ovgrasp-tiny-clip.json").write_text(json.dumps(TINY))
    open_clip = import_open_clip()
    open_clip.add_model_config(folder)
    return "ovgrasp-tiny-clip"


def view_and_masks():
    rng = np.random.default_rng(0)
    img = rng.integers(0, 255, (64, 80, 3), dtype=np.uint8)
    masks = np.zeros((3, 64, 80), bool)
    masks[0, 5:20, 5:30] = True
    masks[1, 30:60, 40:70] = True
    masks[2, :, :40] = True
    return img, masks


def test_offline_env_is_set_before_open_clip(tiny_model_name):
    assert os.environ.get("HF_HUB_OFFLINE") == "1"


def test_random_init_shapes_and_round_trip(tiny_model_name, tmp_path):
    import torch
    from safetensors.torch import save_file

    from ovgrasp_studio.grounding.scorer import make_scorer

    torch.manual_seed(0)
    clip = make_scorer("clip", model_name=tiny_model_name, pretrained=None)
    assert clip.weights_kind == "none" and clip.embed_dim == 32 and clip.image_size == 32
    img, masks = view_and_masks()
    text = clip.encode_text(["the handle of a mug", "a mug"])
    emb = clip.encode_masks(img, masks)
    assert text.shape == (2, 32) and emb.shape == (3, 32)
    np.testing.assert_allclose(np.linalg.norm(text, axis=1), 1, atol=1e-5)
    np.testing.assert_allclose(np.linalg.norm(emb, axis=1), 1, atol=1e-5)
    s = clip.score(text, emb)
    np.testing.assert_allclose(s, text @ emb.T, atol=1e-6)
    assert clip.score(text[0], emb).shape == (3,)

    pt = tmp_path / "tiny.pt"
    torch.save(clip.model.state_dict(), pt)                       # a state dict: loadable with weights_only
    st = tmp_path / "tiny.safetensors"
    save_file({k: v.contiguous() for k, v in clip.model.state_dict().items()}, str(st))
    for path in (pt, st):
        again = make_scorer("clip", model_name=tiny_model_name, pretrained=str(path))
        assert again.weights_kind == "file"
        np.testing.assert_allclose(again.encode_masks(img, masks), emb, atol=1e-5)
        np.testing.assert_allclose(again.encode_text(["the handle of a mug", "a mug"]), text, atol=1e-5)
    torch.manual_seed(1)
    other = make_scorer("clip", model_name=tiny_model_name, pretrained=None)
    assert not np.allclose(other.encode_masks(img, masks), emb, atol=1e-3)   # the weights matter


def test_local_dir_and_errors(tiny_model_name, tmp_path):
    import torch

    from ovgrasp_studio.grounding.scorer.clip_backend import ClipScorer

    with pytest.raises(NotFoundError, match="not found") as err:
        ClipScorer(tiny_model_name, pretrained=str(tmp_path / "missing.safetensors"))
    assert "local-dir" in err.value.hint
    with pytest.raises(NotFoundError, match="folder not found"):
        ClipScorer(tiny_model_name, pretrained=f"local-dir:{tmp_path / 'nope'}")
    folder = tmp_path / "clipdir"
    folder.mkdir()
    with pytest.raises(NotFoundError, match="open_clip_config.json"):
        ClipScorer(tiny_model_name, pretrained=f"local-dir:{folder}")
    torch.manual_seed(0)
    base = ClipScorer(tiny_model_name)
    (folder / "open_clip_config.json").write_text(json.dumps({"model_cfg": TINY, "preprocess_cfg": {}}))
    torch.save(base.model.state_dict(), folder / "open_clip_pytorch_model.bin")
    loaded = ClipScorer(tiny_model_name, pretrained=f"local-dir:{folder}")
    img, masks = view_and_masks()
    np.testing.assert_allclose(loaded.encode_masks(img, masks), base.encode_masks(img, masks), atol=1e-5)
    bad = tmp_path / "bad.pt"
    torch.save({"visual.proj": torch.zeros(3)}, bad)
    with pytest.raises((InvalidInputError, NotFoundError)):
        ClipScorer(tiny_model_name, pretrained=str(bad))
    with pytest.raises(InvalidInputError, match="empty"):
        base.encode_masks(img, np.zeros((1, 64, 80), bool))


@pytest.mark.slow
def test_vit_b_32_random_init():
    """The paper's model name builds offline (no weights here) and embeds in 512 d."""
    from ovgrasp_studio.grounding.scorer import make_scorer

    clip = make_scorer("clip", model_name="ViT-B-32")
    img, masks = view_and_masks()
    assert clip.encode_masks(img, masks).shape == (3, 512) and clip.default_tau_s == pytest.approx(0.2)
