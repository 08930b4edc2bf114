"""pas: occlusion-aware crowd navigation that uses observed people as sensors.

Layers: ``pas._core`` (C++: ORCA, laser, grids, batched env), ``pas.orca`` (RVO2-like API),
``pas.envs`` (Gymnasium), ``pas.config`` (typed defaults), and the command-line modules
``pas.bench``, ``pas.evaluate``, ``pas.render``, ``pas.pretrain``, ``pas.train``, ``pas.export``,
``pas.infer``.
"""

__version__ = "0.1.0"
