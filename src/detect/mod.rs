//! Object detection and re-identification with ONNX models; frame sources (image folders, video through ffmpeg).
