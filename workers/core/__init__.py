"""The algorithm core: plain subpackages that import only numpy/torch/gymnasium and friends.

Every function here returns values and touches no global state (no global RNG, no global
torch settings beyond what a caller asks for), so the core runs in a notebook with no server.
"""
