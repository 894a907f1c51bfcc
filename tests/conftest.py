"""Test configuration: float64 so optima compare exactly, rank promotion is an error, and two
CPU devices, so the exact DP's row split over cores runs (and is checked) throughout."""

import os

os.environ.setdefault("MPLBACKEND", "Agg")

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)
jax.config.update("jax_numpy_rank_promotion", "raise")
jax.config.update("jax_num_cpu_devices", 2)
