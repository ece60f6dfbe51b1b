"""The DEM-calibrated raft: a continuum raft whose law comes from short DEM runs."""
