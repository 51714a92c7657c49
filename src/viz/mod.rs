//! Visualisation: plots, annotated frames and video, HTML reports.
