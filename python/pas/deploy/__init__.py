"""The deployment layer: TorchScript export, LCM messages, the inference process and its tools.

- ``pas.deploy.export``: a run's policy to a checked TorchScript file (``python -m pas.export``).
- ``pas.deploy.lcm_msgs``: the guarded LCM message codecs.
- ``pas.deploy.infer``: the inference process between the driver and the policy.
- ``pas.deploy.lcm_tools``: listen / spy on the pas channels.
"""
