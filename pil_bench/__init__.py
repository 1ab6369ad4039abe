"""pil-bench: a processor-in-the-loop bench for quadrotor flight controllers over MAVLink HIL."""

import os

# The bench's linear algebra is on matrices of a few rows: a BLAS thread pool only adds latency
# (a multi-threaded matrix exponential on a loaded machine took 10 ms, a missed realtime
# deadline), and its threads' start is CPU every process pays. Set before
# numpy is first imported; a user's explicit setting wins.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

__version__ = "0.1.0"
