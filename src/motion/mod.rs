//! Motion models: the Kalman filters of SORT (7-state u,v,s,r) and DeepSORT/ByteTrack (8-state x,y,a,h).
