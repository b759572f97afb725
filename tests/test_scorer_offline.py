"""The offline dual-encoder scorer: the Scorer interface, weights round trip, errors, and (slow) quality."""

import json

import numpy as np
import pytest

from ovgrasp_studio.errors import InvalidInputError, NotFoundError
from ovgrasp_studio.grounding.scorer import Scorer, make_scorer, score_views
from ovgrasp_studio.grounding.scorer.dual_encoder import (CONFIG_NAME, WEIGHTS_DIR, WEIGHTS_NAME, DualEncoderConfig,
                                                          build_model, save_dual_encoder, tower_input)


@pytest.fixture(scope="module")
def random_scorer(tmp_path_factory):
    import torch

    torch.manual_seed(0)
    cfg = DualEncoderConfig(tau_s=0.37)
    model = build_model(cfg).eval()
    folder = tmp_path_factory.mktemp("offline_scorer")
    save_dual_encoder(model, cfg, folder)
    return model, folder, make_scorer("offline", directory=folder)


def image_and_masks():
    rng = np.random.default_rng(1)
    img = rng.integers(0, 255, (96, 96, 3), dtype=np.uint8)
    masks = np.zeros((4, 96, 96), bool)
    masks[0, 10:30, 10:50] = True
    masks[1, 40:90, 20:40] = True
    masks[2, 5:8, 80:83] = True
    masks[3] = True
    return img, masks


def test_interface_shapes_and_normalisation(random_scorer):
    _, _, scorer = random_scorer
    assert isinstance(scorer, Scorer) and scorer.name == "offline"
    assert scorer.default_tau_s == pytest.approx(0.37)            # from the config JSON
    img, masks = image_and_masks()
    text = scorer.encode_text(["the handle of a mug", "a mug's grip", "a hammer"])
    emb = scorer.encode_masks(img, masks)
    assert text.shape == (3, 128) and emb.shape == (4, 128) and emb.dtype == np.float32
    np.testing.assert_allclose(np.linalg.norm(text, axis=1), 1, atol=1e-5)
    np.testing.assert_allclose(np.linalg.norm(emb, axis=1), 1, atol=1e-5)
    s = scorer.score(text, emb)
    assert s.shape == (3, 4) and np.all(np.abs(s) <= 1 + 1e-6)
    np.testing.assert_allclose(s, text @ emb.T, atol=1e-6)
    np.testing.assert_allclose(scorer.encode_text(["a hammer"])[0], text[2], atol=1e-6)     # cached, same value
    one = scorer.encode_masks(img, masks[1])                        # a single (H,W) mask
    np.testing.assert_allclose(one[0], emb[1], atol=1e-4)


def test_weights_round_trip_through_safetensors(random_scorer):
    import torch

    model, folder, scorer = random_scorer
    img, masks = image_and_masks()
    x = tower_input(img, masks, scorer.config)
    assert x.shape == (4, 8, 48, 48) and x.dtype == np.uint8
    assert (x[:, 3].max(axis=(1, 2)) == 255).all() and (x[:, 7].max(axis=(1, 2)) == 255).all()   # mask channels
    with torch.inference_mode():
        ref = model.half().float().image(torch.from_numpy(x)).numpy()     # weights are stored as fp16
    np.testing.assert_allclose(scorer.encode_masks(img, masks), ref, atol=2e-3)
    cfg = json.loads((folder / CONFIG_NAME).read_text())
    assert cfg["embed_dim"] == 128 and (folder / WEIGHTS_NAME).stat().st_size < 4e6


def test_missing_and_mismatched_weights(tmp_path, random_scorer):
    with pytest.raises(NotFoundError, match="not found") as err:
        make_scorer("offline", directory=tmp_path)
    assert "train scorer" in err.value.hint
    _, folder, _ = random_scorer
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / WEIGHTS_NAME).write_bytes((folder / WEIGHTS_NAME).read_bytes())
    (bad / CONFIG_NAME).write_text(json.dumps({**DualEncoderConfig().to_dict(), "embed_dim": 64}))
    with pytest.raises(InvalidInputError, match="does not match"):
        make_scorer("offline", directory=bad)
    with pytest.raises(InvalidInputError, match="unknown scorer"):
        make_scorer("siglip")
    again = make_scorer("offline", checkpoint=folder / WEIGHTS_NAME)      # the CLI's --scorer-checkpoint form
    assert again.default_tau_s == pytest.approx(0.37)


def test_bad_masks_are_rejected(random_scorer):
    _, _, scorer = random_scorer
    img, masks = image_and_masks()
    with pytest.raises(InvalidInputError, match="empty"):
        scorer.encode_masks(img, np.zeros((2, 96, 96), bool))
    with pytest.raises(InvalidInputError, match="masks must be"):
        scorer.encode_masks(img, masks[:, :50])
    with pytest.raises(InvalidInputError, match="uint8"):
        scorer.encode_masks(img.astype(np.float32), masks)
    with pytest.raises(InvalidInputError, match="phrases"):
        scorer.encode_text([""])


@pytest.mark.slow
@pytest.mark.skipif(not (WEIGHTS_DIR / WEIGHTS_NAME).is_file(), reason="no committed offline scorer weights")
def test_committed_scorer_ranks_the_right_part_on_held_out_objects():
    """On test-split objects the committed scorer puts the right part's mask above the others."""
    from ovgrasp_studio.grounding.scorer.prompts import encode_target
    from ovgrasp_studio.grounding.instruction import TargetPhrase
    from ovgrasp_studio.grounding.views import render_views
    from ovgrasp_studio.objects import load_object
    from ovgrasp_studio.perception.observe import observe

    scorer = make_scorer("offline")
    wins, total = 0, 0
    for name, part in (("mug/045", "handle"), ("hammer/050", "head"), ("bottle/041", "cap")):
        obj = load_object(name)
        cloud = observe([obj], seed=3).cloud
        views = render_views(cloud.points, cloud.colors, 6, 256)
        text = encode_target(scorer, TargetPhrase(obj.category, part, None, ""))
        pid = obj.part_id(part)
        masks, right = [], []
        for v in views:
            part_map = np.where(v.index >= 0, cloud.part_id[np.maximum(v.index, 0)], -1)
            pool = [part_map == p for p in range(len(obj.part_names)) if (part_map == p).sum() >= 30] + [part_map >= 0]
            if not (part_map == pid).sum() >= 30:
                masks.append(np.zeros((0, *v.index.shape), bool))
                right.append(None)
                continue
            masks.append(np.stack(pool))
            right.append(next(i for i, m in enumerate(pool) if (m == (part_map == pid)).all()))
        for s, r in zip(score_views(scorer, text, views, masks), right):
            if r is not None:
                total += 1
                wins += int(np.argmax(s) == r)
    assert total >= 10 and wins / total >= 0.8
