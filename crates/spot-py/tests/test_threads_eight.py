"""Eight Python threads calling :func:`spot.detect` at once get exactly the
results of serial calls (issue 13, load): every method, small frames, each
frame detected by several threads in an interleaved order. Cost: about a
second."""

from __future__ import annotations

import threading

import numpy as np

import spot

METHODS = ["adaptive", "zernike", "gauss", "centroid", "fpga", "fpga-fixed"]


def test_eight_threads_at_once_equal_serial_calls():
    stack, _ = spot.simulate("paper1-discs", seed=13, frames=4)
    frames = [np.ascontiguousarray(f) for f in stack]
    jobs = [(m, i) for m in METHODS for i in range(len(frames))]
    serial = {(m, i): spot.detect(frames[i], m) for m, i in jobs}
    got: dict = {}
    errors = []
    start = threading.Barrier(8)

    def worker(k: int) -> None:
        try:
            start.wait()  # all eight enter the native code together
            # Each thread runs every job, starting at a different offset, so
            # the same (method, frame) is in flight on several threads at once.
            for n in range(len(jobs)):
                key = jobs[(n + 3 * k) % len(jobs)]
                got.setdefault(key, []).append(spot.detect(frames[key[1]], key[0]))
        except BaseException as e:  # noqa: BLE001 - reported below
            errors.append(e)

    threads = [threading.Thread(target=worker, args=(k,)) for k in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors, errors
    for key, results in got.items():
        assert len(results) == 8, key
        for r in results:
            assert r.tobytes() == serial[key].tobytes(), key
    assert sum(len(serial[k]) for k in serial) > 0, "the frames have spots"
