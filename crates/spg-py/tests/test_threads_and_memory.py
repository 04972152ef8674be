"""The GIL is released while the SPG steps, and stepping does not leak."""

import resource
import sys
import threading
import time

import numpy as np

import spg
from conftest import SCENES


def generator():
    scene = spg.Scene.load(SCENES / "table1_c.toml")
    return spg.SetPointGenerator.from_scene(scene), np.array(scene.q0)


def test_another_thread_runs_while_one_steps():
    """A thread that wakes every half millisecond gets the GIL at its own pace while another
    thread steps 10⁵ times. Were the GIL held through `step`, the waking thread would get it
    only when Python forces the stepping thread to yield, at most once per switch interval
    (5 ms): 200 times a second. Released while the step works in Rust, it is free for the
    waking thread most of the time."""
    gen, q = generator()
    qdot = np.zeros(7)
    wakes = 0
    done = threading.Event()

    def wake():
        nonlocal wakes
        while not done.is_set():
            time.sleep(0.0005)
            wakes += 1

    interval = sys.getswitchinterval()
    sys.setswitchinterval(0.005)
    waker = threading.Thread(target=wake)
    waker.start()
    start = time.perf_counter()
    try:
        for k in range(100_000):
            gen.step(k * 0.002, q, qdot)
    finally:
        elapsed = time.perf_counter() - start
        done.set()
        waker.join()
        sys.setswitchinterval(interval)
    rate = wakes / elapsed
    print(f"{wakes} wakes in {elapsed:.2f} s: {rate:.0f}/s")
    # 2.5 times what a held GIL allows; a free GIL gives the sleep's own rate (~1700/s here).
    assert rate > 2.5 / 0.005, f"{rate:.0f} wakes per second: the GIL is held while stepping"


def rss_kib():
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss


def test_a_million_steps_do_not_grow_the_memory():
    gen, q = generator()
    qdot = np.zeros(7)
    for k in range(10_000):
        gen.step(k * 0.002, q, qdot)
    gen.report()
    after_1e4 = rss_kib()
    for k in range(10_000, 1_000_000):
        gen.step(k * 0.002, q, qdot)
        if k % 100_000 == 0:
            gen.report()
    after_1e6 = rss_kib()
    assert after_1e6 - after_1e4 < 5 * 1024, (after_1e4, after_1e6)
