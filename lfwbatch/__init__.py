"""lfwbatch: model-based monitoring of linear friction welders (LF60 in-plane axis)."""

__version__ = "0.1.0"
