//! Sparse optical flow on grayscale buffers: pyramids, Shi-Tomasi corners, pyramidal Lucas-Kanade, global motion.
