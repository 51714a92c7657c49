//! File formats: MOTChallenge, KITTI tracking, OTB, JSON Lines, and atomic output files.
