//! Look-back tracking: a slow detector thread and a fast motion thread, stale detections marched to the present.
