"""The evaluation layer: one episode runner, the paper's metrics, and the tools around them.

- ``pas.eval.episodes``: the deterministic episode runner that validation, selection and
  evaluation share (library; no torch).
- ``pas.eval.metrics``: SPEC section 5 metrics and the image similarity (library; no torch).
- ``pas.eval.evaluate``, ``render``, ``table``, ``report``, ``bench``: command lines.
"""
