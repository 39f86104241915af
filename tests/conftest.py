"""Settings shared by every test module."""

import os

import torch

if os.environ.get("PYTEST_XDIST_WORKER"):
    # One torch thread per pytest-xdist worker: the workers already use every core, and torch's
    # own threads on top of them would only contend for the same cores.
    torch.set_num_threads(1)
