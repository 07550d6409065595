"""Robustness to occlusion and lighting: IRLS weights, the illumination field, the global
normalisation, the offset tracker, and the robust servos built from them."""
