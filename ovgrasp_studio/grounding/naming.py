"""Which of the clusters on the table is the object the instruction names ("the mug", "the kettle").

Each cluster is rendered alone, as the views stage renders the chosen instance (grounding.views:
point splats from NAMING_VIEWS virtual cameras around it), its silhouette in each view is one
mask, and the scorer scores the mean of those masks' embeddings against the whole-object prompt
ensemble of the named object (prompts.encode_target with no part): Eq. (2) at the level of
objects. This is the image the offline scorer was trained on; a cluster's projected mask in the
camera image is not (an earlier attempt with those crops named the right object in 10 of 35
validation asks, below chance).

On 80 validation scenes of 2-4 seen-category objects (benchmarks/results/naming.md): the named
object in 89.4 % of 189 asks (chance 26 %); with a namesake on the table, the object a relation
names in 86 % of 200 asks. 2 views do as well as 4 (chosen there, with NAME_MARGIN).
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

NAMING_VIEWS = 2             # views per cluster (2 and 4 tie on validation: benchmarks/results/naming.md)
NAMING_SIZE = 224            # pixels, each side


def cluster_embedding(scorer, points: np.ndarray, colors: np.ndarray, n_views: int = NAMING_VIEWS,
                      size: int = NAMING_SIZE) -> np.ndarray:
    """(D,) the L2-normalised mean of the scorer's embeddings of the cluster's silhouettes."""
    from ovgrasp_studio.grounding.views import render_views

    views = render_views(points, colors, n_views=n_views, image_size=size)
    emb = np.stack([scorer.encode_masks(v, v.index >= 0)[0] for v in views if (v.index >= 0).any()])
    mean = emb.mean(axis=0)
    return (mean / max(float(np.linalg.norm(mean)), 1e-12)).astype(np.float32)


def name_scores(scorer, object_word: str, clusters: Sequence[tuple[np.ndarray, np.ndarray]]) -> np.ndarray:
    """(C,) cosine of each (points, colors) cluster with "a <object_word>" (the prompt ensemble)."""
    from ovgrasp_studio.grounding.instruction import TargetPhrase
    from ovgrasp_studio.grounding.scorer import encode_target

    text = encode_target(scorer, TargetPhrase(object=object_word, part=None, relation=None, raw=object_word))
    return np.array([float(text @ cluster_embedding(scorer, p, c)) for p, c in clusters], np.float32)
