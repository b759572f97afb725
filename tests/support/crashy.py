"""Stand-ins for a native library that aborts the interpreter (run in a child process)."""

import os

import numpy as np


def abort_when_preprocessing(vertices, faces, params):
    if params["preprocess_mode"] != "off":
        os.abort()                                   # what CoACD does on some meshes: no exception
    return [(np.asarray(vertices, np.float64)[:4], np.asarray(faces, np.int64)[:4])]


def always_abort(vertices, faces, params):
    os.abort()
