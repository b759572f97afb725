"""Branch B of the paper: instruction → target phrase, views of the cloud, SAM masks, scores, 3D fusion.

Submodules are imported on use (SAM pulls in onnxruntime/torch): ``grounding.instruction``,
``grounding.views``, ``grounding.sam``; ``grounding.naming`` tells which cluster on the table
is the object the instruction names.
"""
