"""Vision-language scorers for Eq. (2): s_{v,k} = cos(text, masked crop), behind one factory.

- ``make_scorer("offline")``: the project's own dual encoder (weights in assets/scorer/).
- ``make_scorer("clip", model_name=..., pretrained=...)``: open_clip CLIP with user weights.
- ``score_views``: one phrase against every view's masks; ``encode_target``: a TargetPhrase's
  prompt ensemble (prompts.py). torch/open_clip load on first use.
"""

from ovgrasp_studio.grounding.scorer.base import Scorer, cosine_scores, score_views
from ovgrasp_studio.grounding.scorer.crops import CropSpec, masked_crops
from ovgrasp_studio.grounding.scorer.factory import SCORER_NAMES, default_scorer, make_scorer
from ovgrasp_studio.grounding.scorer.prompts import encode_target, target_phrases

__all__ = ["SCORER_NAMES", "CropSpec", "Scorer", "cosine_scores", "default_scorer", "encode_target", "make_scorer",
           "masked_crops", "score_views", "target_phrases"]
