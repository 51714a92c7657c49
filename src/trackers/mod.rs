//! Trackers by detection. Each tracker is one file that reads like its paper.
