"""Helpers of the tests and the benchmarks: the repository's files, synthetic data, TUI driving.

``paths`` names the shipped profiles and examples by absolute path, so that
no test depends on the folder it is run from; ``synthetic`` makes a hidden
truth and its samples; ``recovery`` checks a calibration against a truth;
``tui`` drives the terminal application and waits on its state.
"""
