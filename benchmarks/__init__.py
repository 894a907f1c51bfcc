"""gaitjax benchmark suite: ``python -m benchmarks [--quick]`` (see ``benchmarks/RESULTS.md``).

Not part of the test suite: CI runs only pytest.  Every figure is measured side by side in
one run, after a warm-up, as the median of several repeats, and reported as a ratio.
"""
