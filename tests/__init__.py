"""planecal's tests, a package so that they import their helpers as ``tests.support``.

With this file pytest's default ("prepend") import mode puts the repository
root, the first folder above without an ``__init__.py``, on ``sys.path``,
whichever folder pytest is started from; the benchmarks, run as modules from
the root (``make bench``), import the same helpers.
"""
