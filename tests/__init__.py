"""The mstd-bench test suite (a package, so that its modules share :mod:`tests.helpers`)."""
