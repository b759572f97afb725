"""Where a mask of the pool came from, as stored in ``segment/masks_<v>.npz: segment``.

A non-negative value is the cloud patch that seeded the SAM prompt (the fast mode); the
negative values below mark the other sources. Kept free of imports so that readers of a
session (the recording) need not load SAM to tell them apart.
"""

GRID_SEGMENT = -1        # a SAM mask from a grid prompt (the "segment everything" mode)
GEOMETRY_SEGMENT = -2    # the top-band proposal (grounding.proposals), not from SAM
WAIST_SEGMENT = -3       # the waist proposal (grounding.proposals), not from SAM
PROPOSAL_NAMES = {GEOMETRY_SEGMENT: "top band", WAIST_SEGMENT: "waist"}
