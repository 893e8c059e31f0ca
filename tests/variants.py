"""The SOaN variants (a reading of each of SOaN's parts, the default first) that the native learners and the exported
learning cells are checked over, bit for bit against the Python learners (test_native_learners,
test_learning_cells)."""

SOAN_VARIANTS = [
    {},
    {"frequency": "myopic", "evaluation": "interpolate", "alpha_f": 0.05},
    {"target": "optimistic", "new_max": "restart"},
    {"option": "skip-frequency", "qmax_init": "q0", "f0": 0.5},
    {"option": "neutral", "evaluation": "swing", "swing_threshold": 0.7, "tol": 0.0},
    {"frequency": "farsighted", "option": "neutral", "alpha_max": 0.5, "target": "optimistic"},
]
