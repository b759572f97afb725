"""Views of instances whose library mesh changed since labelling: skipped on request, found, excluded."""

import pytest

from ovgrasp_studio.datagen.reader import load_split
from ovgrasp_studio.datagen.views import ViewCache, prerender
from ovgrasp_studio.errors import InvalidInputError

from test_generation_timed_training import INSTANCES, ROOT, tiny_dataset

pytestmark = pytest.mark.skipif(not (ROOT / "data" / "grasps" / "train" / "box" / "000.npz").exists(),
                                reason="no grasp labels")


def test_a_stale_view_fails_or_is_skipped_on_request(tmp_path):
    cache = ViewCache(tmp_path / "views")
    tasks = [("box/000", 7, "0" * 64)]             # a mesh hash the library's box/000 does not have
    with pytest.raises(InvalidInputError, match="another version of its mesh"):
        prerender(tasks, cache, workers=1, progress=False)
    assert prerender(tasks, cache, workers=1, progress=False, skip_stale=True) == 0
    assert not cache.path("box/000", 7).exists()


def test_unrendered_instances_are_found_and_can_be_excluded(tmp_path, monkeypatch):
    data, cache = tiny_dataset(tmp_path)
    monkeypatch.setenv("OVGRASP_CACHE", str(cache))
    missing = INSTANCES[1]
    dataset = load_split(data, "train", per_view=True)
    next(dataset.cache.root.rglob(f"{missing.split('/')[0]}/{missing.split('/')[1]}/*.npz")).unlink()
    assert dataset.unrendered_instances() == [missing]
    kept = load_split(data, "train", per_view=True, exclude=[missing])
    assert [g.name for g in kept.instances] == [INSTANCES[0]] and kept.unrendered_instances() == []
