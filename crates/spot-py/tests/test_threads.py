"""Threads: the GIL is released while Rust works, so Python threads calling
``detect`` concurrently get the serial results and run in parallel.

Timings are measured and printed, never asserted (the machine is shared)."""

from __future__ import annotations

import math
import os
import threading
import time

import numpy as np

import spot


def _work():
    stack, _ = spot.simulate("paper1-discs", seed=31, frames=24)
    return [np.ascontiguousarray(f) for f in stack]


def test_four_threads_equal_serial_and_report_the_speed_up(measure):
    frames = _work()
    method = "adaptive"
    spot.detect(frames[0], method)  # warm up (page in the code, rayon pool)

    def serial_run():
        return [spot.detect(f, method) for f in frames]

    def threaded_run():
        results = [None] * len(frames)
        errors = []

        def worker(k: int) -> None:
            try:
                for i in range(k, len(frames), 4):
                    results[i] = spot.detect(frames[i], method)
            except BaseException as e:  # noqa: BLE001 - reported below
                errors.append(e)

        threads = [threading.Thread(target=worker, args=(k,)) for k in range(4)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        assert not errors, errors
        return results

    def batch_run():
        return spot.detect(frames, method)

    # Interleaved, best of three: the machine is shared, so the minimum is the
    # least disturbed estimate of each.
    # CPU seconds per wall second of the best run shows the concurrency
    # itself (above 1 only if the GIL is released), even when a loaded machine
    # hides the wall-clock gain.
    best = {"serial": math.inf, "threads": math.inf, "batch": math.inf}
    cpu = {}
    out = {}
    for _ in range(3):
        for name, run in (("serial", serial_run), ("threads", threaded_run), ("batch", batch_run)):
            t0, c0 = time.perf_counter(), time.process_time()
            out[name] = run()
            wall, used = time.perf_counter() - t0, time.process_time() - c0
            if wall < best[name]:
                best[name], cpu[name] = wall, used / wall
    serial, results, batch = out["serial"], out["threads"], out["batch"]
    for i, (a, b) in enumerate(zip(serial, results)):
        assert a.tobytes() == b.tobytes(), f"frame {i}: threaded result differs from serial"
    for i, (a, b) in enumerate(zip(serial, batch)):
        a = a.copy()
        a["frame"] = i
        assert a.tobytes() == b.tobytes()
    t_serial, t_threads, t_batch = best["serial"], best["threads"], best["batch"]

    n = len(frames)
    measure(
        f"{method} on {n} frames of {frames[0].shape[1]}x{frames[0].shape[0]} px, {os.cpu_count()} cores: "
        f"serial {1e3 * t_serial / n:.2f} ms/frame; 4 Python threads {1e3 * t_threads / n:.2f} ms/frame "
        f"(x{t_serial / t_threads:.2f}); one list call (rayon) {1e3 * t_batch / n:.2f} ms/frame (x{t_serial / t_batch:.2f}); "
        f"best of 3; CPU/wall serial {cpu['serial']:.2f}, threads {cpu['threads']:.2f}, list {cpu['batch']:.2f}; "
        f"load average {os.getloadavg()[0]:.1f}"
    )


def test_concurrent_calls_of_different_methods_do_not_interfere():
    stack, _ = spot.simulate("paper2-small", seed=5, frames=8)
    frames = list(stack)
    methods = ["gauss", "centroid", "fpga", "fpga-fixed"]
    expected = {m: [spot.detect(f, m) for f in frames] for m in methods}
    got = {}

    def worker(m):
        got[m] = [spot.detect(f, m) for f in frames for _ in range(2)][::2]

    threads = [threading.Thread(target=worker, args=(m,)) for m in methods]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for m in methods:
        assert all(a.tobytes() == b.tobytes() for a, b in zip(expected[m], got[m])), m
