"""The learned blue-noise dither mask (a gridded point-pattern filter from :mod:`e2e_apps.core`).

# TEMPORARY PLACEHOLDER: the lead replaces this file with the real implementation.
# Contract used by e2e_apps.halftone.masks.load_mask("learned", size, seed):
#     learned_mask(shape, seed) -> float array of exactly `shape` (H, W), values in [0, 1),
#     toroidal (tileable), deterministic for a seed; load_mask rank-normalises the result.
# Raising NotImplementedError makes the benchmark skip "learned" with a note.
"""


def learned_mask(shape, seed=0):
    """Return the learned dither mask of ``shape`` ``(H, W)`` for ``seed`` (pending)."""
    raise NotImplementedError("learned mask: pending")
