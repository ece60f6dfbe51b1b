"""Speed against error: the raft models' ladder measured against the face-value DEM raft."""
