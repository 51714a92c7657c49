//! Synthetic scenes with ground truth: textured background, moving and occluding objects, MOTChallenge output.
