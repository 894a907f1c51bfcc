"""Beyond the discrete answer: the soft-min DP and its marginals (``soft_dp``), continuous
refinement of a path by least squares (``refine``), self-calibration of segment lengths
(``calibrate``)."""
