"""The background load of the thread-scaling runs (benchmarks/scripts/thread_scaling.py, int8_peers.py): condition
"idle" starts nothing, "loadN" N busy processes (`while True: pass`) for the duration of the `with` block. Standard
library only."""
import contextlib
import multiprocessing
import os
import sys
import time


def busy():
    while True:
        pass


def load1():
    """The 1-minute load average."""
    return os.getloadavg()[0]


def check_condition(condition, prog):
    if condition != "idle" and not (condition.startswith("load") and condition[4:].isdigit()):
        sys.exit(f"{prog}: unknown condition '{condition}' (idle or loadN)")


@contextlib.contextmanager
def background_load(condition):
    procs = []
    if condition.startswith("load"):
        procs = [multiprocessing.Process(target=busy, daemon=True) for _ in range(int(condition[4:]))]
        for p in procs:
            p.start()
        time.sleep(2)
    try:
        yield
    finally:
        for p in procs:
            p.terminate()
            p.join()
