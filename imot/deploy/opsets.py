"""The ONNX opsets the exporter can write, apart from the exporter so that ``imot export``'s parser needs no torch."""

from __future__ import annotations

DEFAULT_OPSET = 18
#: The dynamo exporter builds opset 18 graphs and converts them upwards; it cannot go below 18.
MIN_OPSET = 18


def max_opset() -> int:
    """The newest opset the installed ``onnx`` package knows (the version converter's upper limit)."""
    import onnx

    return int(onnx.defs.onnx_opset_version())
