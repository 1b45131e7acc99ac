"""inkface wire protocol: parameters, datagrams, sessions, decimation, recordings, FAPs.

Pure and sans-IO: no sockets, no clock reads, no threads. Time is passed in.
"""

from __future__ import annotations

from ._errors import InkfaceError, ProtocolError
from ._params import (
    EYES_SLICE,
    MOUTH_SLICE,
    NEUTRAL,
    PARAM_COUNT,
    PARAMETERS,
    POSE_SLICE,
    ParameterSpec,
    dequantise,
    param_index,
    quantisation_step,
    quantise,
)

__version__ = "0.1.0"

__all__ = [
    "EYES_SLICE",
    "InkfaceError",
    "MOUTH_SLICE",
    "NEUTRAL",
    "PARAMETERS",
    "PARAM_COUNT",
    "POSE_SLICE",
    "ParameterSpec",
    "ProtocolError",
    "__version__",
    "dequantise",
    "param_index",
    "quantisation_step",
    "quantise",
]
