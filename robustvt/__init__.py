"""robustvt: design and robustness analysis of visual tracking controllers.

Implements the image-space controller of Tsai and Song with the robust
quantization law (17), simulated against a 3-D truth plant, and the
analysis of its robustness constants.
"""

from importlib.metadata import version as _version

__version__ = _version("robustvt")
