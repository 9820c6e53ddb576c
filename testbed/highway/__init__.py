"""The highway-env testbed (``pip install -e ".[highway]"``): DeepGuard on a driving environment
it did not write, with traffic and real collisions. See ``docs/highway.md``."""
