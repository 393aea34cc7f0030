"""The paper's numbers that the report sets beside codescape's (Vaish & Brock, RA-L 2026)."""

__all__ = ["PAPER"]

#: the paper's headline numbers (sections "Results", "Co-Design Space Exploration", "Ablation")
PAPER = {
    "margin": {"locomotion_84": (29.0, "ga"), "locomotion_155": (54.0, "cma-es"), "manipulation_216": (25.0, None),
               "manipulation_320": (39.0, None)},
    "margin_mean": 36.0,
    "efficiency": {"cma-es": 80.0, "ga": 270.0, "adam": 950.0},
    "efficiency_task": "locomotion_155",
    "ablation_gap": {"pfo": 58.0, "gc-pfo-no-p2": 50.1, "gc-pfo-no-p3": 14.9},
    "patterns": [
        "1. within a region quality varies along a low-dimensional manifold (a steep eigenspectrum)",
        "2. higher-quality regions have a greater effective dimensionality",
        "3. morphology and control contributions become more balanced as quality improves",
    ],
}
