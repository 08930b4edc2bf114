# The paper scenario ("circle_crossing", SPEC section 2): the defaults of python/pas/config.py.
#
# Nothing to override: 6 humans of radius U[0.3, 0.4) m at U[0.5, 1.5) m/s on a 4 m circle,
# holonomic robot (radius 0.3 m, 2 m/s, 1 m/s^2), dt 0.25 s, 200 steps (50 s), 1440-beam laser,
# 100 x 100 grids of 0.1 m with a 3 m field of view, T_O = 4.
#
# Use:  python -m pas.evaluate --method gt-orca --config configs/paper.yaml --out result.json
# Files in configs/ hold overrides only; every default and its valid range lives in config.py.
