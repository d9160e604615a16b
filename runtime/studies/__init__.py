"""Studies: declarative plans of many simulations, run in resumable chunks, with their outputs.

``paper`` reproduces the paper's Figs 6–17 and Table 4 (DESIGN §8): ``vbigen study paper``.
"""

STUDIES = ("paper",)
