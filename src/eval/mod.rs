//! Evaluation equal to the reference tools: TrackEval HOTA / CLEAR / Identity / Count, KITTI, OTB, detection metrics.
