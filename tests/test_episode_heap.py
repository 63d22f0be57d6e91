"""The heap housekeeping of run_episode in a forked worker."""

import os

import pytest

from kintsugi import episode


@pytest.mark.skipif(not hasattr(os, "fork") or not os.path.exists("/proc/self/statm"), reason="needs fork and /proc")
def test_a_forked_worker_measures_memory_growth_from_its_parent():
    # a forked child's resident memory starts below its parent's and rises as it touches the
    # pages it shares: its heap refresh must not read that as growth
    big = [bytearray(1 << 20) for _ in range(64)]  # the parent holds 64 MB more than before
    parent = episode._resident()
    r, w = os.pipe()
    pid = os.fork()
    if pid == 0:  # pragma: no cover - the child
        try:
            os.write(w, f"{episode._resident_at_refresh[0]} {episode._resident()}".encode())
        finally:
            os._exit(0)
    os.close(w)
    base, own = map(int, os.read(r, 100).split())
    os.close(r)
    os.waitpid(pid, 0)
    assert base >= parent * 0.95
    assert base >= own
    del big
