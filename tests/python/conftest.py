"""Fixtures of the Python tests: the shared ones (the binary, the model
cache, daemons, free ports) live in dirigible_daemon.py."""

from dirigible_daemon import (  # noqa: F401 (fixtures and hooks are found by name)
    ROOT,
    Daemon,
    cache_dir,
    daemons,
    dirigible,
    free_port,
    pytest_configure,
    pytest_unconfigure,
)
