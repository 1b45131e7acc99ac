"""inkface: a webcam face drives a hand-drawn cartoon face on other machines.

After Buck et al., "Performance-Driven Hand-Drawn Animation" (NPAR 2000). The packages:

* ``inkface.protocol``: the wire format, sessions, recordings, FAP/OSF/VMC codecs (sans-IO;
  imports nothing else of ours);
* ``inkface.sender``: capture, the face tracker, calibration, the sending daemon;
* ``inkface.receiver``: art sets, blend mapping, morphing, GL rendering, sinks, the daemon;
* ``inkface.artsets``: the bundled drawings;
* this package's own modules (``inkface.cli``, ``inkface.commands``, ``inkface.bench``,
  ``inkface.authoring``): the application that composes them. sender and receiver never
  import each other, and nothing below imports this layer (``tests/test_layering.py``).
"""

from inkface._version import __version__

__all__ = ["__version__"]
