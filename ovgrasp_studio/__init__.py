"""ovgrasp-studio: open-vocabulary 6-DoF grasping you can see into.

Layers (arrows point down; nothing low imports anything high):
lie ← objects/gripper ← perception/simulation ← generation/grounding ← ranking ← pipeline
← session ← recording/notebook/report/bench ← cli
"""

__version__ = "0.1.0"
