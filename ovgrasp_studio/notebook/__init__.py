"""The studio in JupyterLab: ipywidgets panels over finished sessions.

    from ovgrasp_studio.notebook import SessionPanel, BatchPanel, FailureBrowser, MaskEditor
    SessionPanel.open(session_id)          # sliders → ranking, g*, cached outcome, viewer
    BatchPanel.open(session_ids)           # sliders → GSR / SAR / H-Mean, GSR–SAR curve
    FailureBrowser.open(session_ids)       # filter failures by type, category, parameter set
    MaskEditor.open(session_id, view=0)    # fix a grounding mask → re-fuse, re-rank, re-judge

Widgets and the engine are separate: notebook.whatif and notebook.sessions hold no widgets.
"""

import os

# rerun-notebook reads this at import: keep its JavaScript local (facts.md), unless set.
os.environ.setdefault("RERUN_NOTEBOOK_ASSET", "inline")

from ovgrasp_studio.notebook.tuning import BatchPanel, SessionPanel, tuning_panel  # noqa: E402

__all__ = ["BatchPanel", "SessionPanel", "tuning_panel"]
