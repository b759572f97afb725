"""The studio in JupyterLab: ipywidgets panels over finished sessions.

    from ovgrasp_studio.notebook import SessionPanel, BatchPanel, FailureBrowser, MaskEditor
    SessionPanel.open(session_id)          # sliders → ranking, g*, cached outcome, viewer
    BatchPanel.open(session_ids)           # sliders → GSR / SAR / H-Mean, GSR–SAR curve
    FailureBrowser.open(session_ids)       # filter failures by type, category, parameter set
    MaskEditor.open(session_id, view=0)    # fix a grounding mask → re-fuse, re-rank, re-judge

Only widgets live here; their engines are the library's (pipeline.live, pipeline.whatif,
pipeline.sessions), so the CLI, the report and the bench never import ipywidgets. Importing
this package changes nothing in the environment: the embedded viewer sets its local asset
mode (RERUN_NOTEBOOK_ASSET) itself, just before rerun-notebook loads (notebook/viewer.py).
"""

from ovgrasp_studio.notebook.tuning import BatchPanel, SessionPanel, tuning_panel

__all__ = ["BatchPanel", "SessionPanel", "tuning_panel"]
