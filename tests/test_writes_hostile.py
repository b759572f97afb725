"""Writes outside the session files proper never follow a planted link out of their folder
(issue #19: "nothing the tool writes follows a symlink out of the store").

Each write is tried with a directory link (the folder it writes into -> a folder outside) and
a file link (the file it writes -> a victim file outside); either is refused (or, for the text
cache, skipped: a cache costs speed, never a write elsewhere), and nothing outside changes:

- the mask editor's exports (notebook/corrections.export_png, export_coco) into the default
  ``<session>/exports`` (inside the store: written through safepath)
- the SAM embedding cache kept in the session (pipeline/sam_embeddings: Session.save_array)
- the SAM decoder cache, ``cache_dir()/sam-derived`` (grounding/sam/onnx_backend.pruned_decoder)
- the scorer's text cache, ``cache_dir()/scorer/minilm-*.npz`` (grounding/scorer/text_encoder)
- the scorer's crop cache, ``cache_dir()/scorer/obs-*/`` (grounding/scorer/data.build_crop_dataset)
- the convex-hull cache, ``cache_dir()/hulls/`` (objects/collision)
"""

import os
import shutil
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from support.studio import copy_session

from ovgrasp_studio.safepath import UnsafePathError, root_for
from ovgrasp_studio.session import SessionStore

VICTIM = "export PATH=$PATH:~/bin\n"


class Outside:
    """A folder and a victim file outside every root, and what they held."""

    def __init__(self, base: Path):
        self.folder = base / "outside"
        self.folder.mkdir()
        self.victim = base / "victim.txt"
        self.victim.write_text(VICTIM)

    def untouched(self) -> bool:
        return (list(self.folder.iterdir()) == [] and self.victim.read_text() == VICTIM
                and not self.victim.is_symlink())


def plant(link: Path, to: Path, kind: str) -> None:
    """kind "dir": ``link`` (a folder we write into) points at ``to``; "file": the file we write does."""
    link.parent.mkdir(parents=True, exist_ok=True)
    if link.is_dir() and not link.is_symlink():
        link.rmdir()
    link.symlink_to(to)


@pytest.fixture(params=["dir", "file"])
def kind(request):
    return request.param


@pytest.fixture
def outside(tmp_path):
    return Outside(tmp_path)


@pytest.fixture
def cache(tmp_path, monkeypatch):
    root = tmp_path / "cache"
    root.mkdir()
    monkeypatch.setenv("OVGRASP_CACHE", str(root))
    return root


def test_root_for():
    assert root_for("/a/b/c.png", "/x", "/a") == Path("/a")
    assert root_for("/a/../x/c.png", "/a") is None and root_for("/ab/c", "/a") is None
    assert root_for("/a", "/a") == Path("/a")


# --- the mask editor's exports -------------------------------------------------------------
@pytest.fixture(scope="module")
def corrected(studio_store, tmp_path_factory):
    from ovgrasp_studio.notebook import corrections
    from ovgrasp_studio.pipeline.live import LiveSession

    root, ids = studio_store
    store = tmp_path_factory.mktemp("corrected-store")
    sid = copy_session(root, ids["success"], "corrected", dest_root=store)
    mask = corrections.original_mask(LiveSession.load(sid, store).ctx, 1).copy()
    mask[:10] = True
    corrections.apply_mask(sid, 1, mask, reason="export me", store_root=store)
    return store, sid


@pytest.mark.parametrize("export", ["png", "coco"])
def test_the_mask_editors_exports_never_follow_a_link_out_of_the_store(corrected, outside, kind, export):
    from ovgrasp_studio.notebook import corrections

    store, sid = corrected
    exports = store / sid / "exports"
    shutil.rmtree(exports, ignore_errors=True)
    written = exports / (f"{sid}_view1.png" if export == "png" else "corrections_coco.json")
    plant(exports if kind == "dir" else written, outside.folder if kind == "dir" else outside.victim, kind)
    try:
        with pytest.raises(UnsafePathError, match="symbolic link"):
            if export == "png":
                corrections.export_png(sid, exports, store_root=store)
            else:
                corrections.export_coco(sid, written, store_root=store)
        assert outside.untouched()
    finally:
        (exports if kind == "dir" else written).unlink()
    # the same export without a link is written where it was asked
    out = (corrections.export_png(sid, exports, store_root=store)[0] if export == "png"
           else corrections.export_coco(sid, written, store_root=store))
    assert out.is_file() and not out.is_symlink() and out.parent == exports


def test_an_export_the_user_sends_outside_the_store_is_written_there(corrected, tmp_path):
    from ovgrasp_studio.notebook import corrections

    store, sid = corrected
    (tmp_path / "mine").symlink_to(tmp_path, target_is_directory=True)    # the user's own link, the user's choice
    paths = corrections.export_png(sid, tmp_path / "mine" / "png", store_root=store)
    assert len(paths) == 2 and all(p.is_file() for p in paths)


# --- the SAM caches ------------------------------------------------------------------------
def test_the_sam_embedding_cache_in_a_session_never_follows_a_link(tmp_path, outside, kind):
    from ovgrasp_studio.pipeline.sam_embeddings import STAGE, SessionEmbeddings

    store = SessionStore(tmp_path / "store")
    with store.create("observation", {}, {}) as session:
        folder = session.path / "stages" / STAGE
        plant(folder if kind == "dir" else folder / "minisam-abc.npy",
              outside.folder if kind == "dir" else outside.victim, kind)
        for use in (lambda e: e.save("minisam-abc", np.zeros((1, 256, 4, 4), np.float32)),
                    lambda e: e.load("minisam-abc")):
            with pytest.raises(UnsafePathError):
                use(SessionEmbeddings(session))
    assert outside.untouched()


def test_the_sam_decoder_cache_never_follows_a_link(tmp_path, cache, outside, kind, monkeypatch):
    from ovgrasp_studio.grounding.sam import onnx_backend

    monkeypatch.setattr(onnx_backend, "_decoder_with_all_tokens",
                        lambda path: (b"graph", np.zeros((2, 2, 2), np.float32)))
    decoder = tmp_path / "decoder.onnx"
    decoder.write_bytes(b"onnx")
    folder = cache / "sam-derived"
    if kind == "dir":
        plant(folder, outside.folder, kind)
    else:
        onnx_backend.pruned_decoder(decoder)                # finds where it writes, then plant there
        graph = next(folder.glob("*.onnx"))
        for f in folder.iterdir():
            f.unlink()
        plant(graph, outside.victim, kind)
    with pytest.raises(UnsafePathError):
        onnx_backend.pruned_decoder(decoder)
    assert outside.untouched()


# --- the scorer's caches -------------------------------------------------------------------
def test_the_scorers_text_cache_never_follows_a_link(cache, outside, kind):
    from ovgrasp_studio.grounding.scorer.text_encoder import MiniLMEncoder

    encoder = MiniLMEncoder()
    encoder._memory = {"the handle of a mug": np.ones(384, np.float32)}
    plant(cache / "scorer" if kind == "dir" else encoder.cache_path, outside.folder if kind == "dir"
          else outside.victim, kind)
    encoder._flush()                                  # a linked cache is skipped: it only costs speed
    assert outside.untouched()
    encoder.cache_path.unlink() if kind == "file" else (cache / "scorer").unlink()
    encoder._flush()
    assert encoder.cache_path.is_file() and not encoder.cache_path.is_symlink()


def test_the_scorers_crop_cache_never_follows_a_link(cache, outside, kind, monkeypatch):
    import ovgrasp_studio.objects.library as library
    from ovgrasp_studio.grounding.scorer import data

    def crops(name, seed, spec, config, use_sam):
        return {"x": np.zeros((1, 2), np.float32), "rel": np.zeros((1, 1), np.float32), "view": np.zeros(1, np.int16),
                "source": np.zeros(1, np.int8), "category": np.array("mug")}

    monkeypatch.setattr(data, "observation_crops", crops)
    monkeypatch.setattr(library, "load_object", lambda name: SimpleNamespace(mesh_hash="0" * 64))
    spec = data.CropDatasetSpec(instances=("mug/000",))
    folder = cache / "scorer" / f"obs-{spec.key(data.DualEncoderConfig())}"
    plant(folder if kind == "dir" else folder / f"mug_000-0-{'0' * 12}.npz",
          outside.folder if kind == "dir" else outside.victim, kind)
    with pytest.raises(UnsafePathError):
        data.build_crop_dataset(spec, progress=False)
    assert outside.untouched()


# --- the hull cache ------------------------------------------------------------------------
def test_the_hull_cache_never_follows_a_link(cache, outside, kind):
    from ovgrasp_studio.objects import collision

    obj = SimpleNamespace(mesh_hash="f" * 64)
    path = collision.cache_path(obj)
    plant(path.parent if kind == "dir" else path, outside.folder if kind == "dir" else outside.victim, kind)
    with pytest.raises(UnsafePathError):
        collision._save(path, [(np.eye(3), np.array([[0, 1, 2]]))])
    assert outside.untouched()
    os.unlink(path.parent if kind == "dir" else path)
    collision._save(path, [(np.eye(3), np.array([[0, 1, 2]]))])
    assert collision._load(path) is not None
