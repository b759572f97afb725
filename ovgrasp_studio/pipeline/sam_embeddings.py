"""SAM image embeddings kept in the session, so an image is encoded once per session.

The encoder is ~1 s of a run on two cores; everything after it (decodes, proposals) is cheap.
A re-run of the segment stage on the same observation (``run --resume`` after a change to the
proposals or the SAM mode) finds the embedding of the same canvas here and decodes only.
Embeddings are stored exactly (float32, 4 MB a canvas): a served embedding gives bit-identical
masks. Bench trials, which never re-segment, do not keep them.
"""

from __future__ import annotations

from contextlib import contextmanager

import numpy as np

from ovgrasp_studio.errors import OvgraspError

STAGE = "sam_cache"          # stages/sam_cache/<backend>-<sha1 of the image>.npy; no manifest record


class SessionEmbeddings:
    """The store a SAM backend's ``embedding_store`` expects, over one session."""

    def __init__(self, session):
        self.session = session

    def load(self, name: str) -> np.ndarray | None:
        if not self.session.has(STAGE, f"{name}.npy"):
            return None
        try:
            array = self.session.load_array(STAGE, name)
        except OvgraspError:                      # unreadable: encode again and overwrite it
            return None
        ok = array.dtype == np.float32 and array.ndim == 4 and array.shape[:2] == (1, 256)
        return array if ok and np.isfinite(array).all() else None

    def save(self, name: str, embedding: np.ndarray) -> None:
        if self.session.writable:
            self.session.save_array(STAGE, name, np.asarray(embedding, np.float32))


@contextmanager
def kept_in(sam, session, keep: bool = True):
    """Serve and keep ``sam``'s embeddings in ``session`` for the block (backends without an
    ``embedding_store`` and ``keep=False`` run as they are)."""
    if not keep or not hasattr(sam, "embedding_store"):
        yield sam
        return
    previous, sam.embedding_store = sam.embedding_store, SessionEmbeddings(session)
    try:
        yield sam
    finally:
        sam.embedding_store = previous
