"""Compiled kernels give the same results however they came into the cache (#19: ``make``
compiles them ahead with ``kinetrack compile``; a fresh machine compiles them on first use)."""

from __future__ import annotations

import os
import subprocess
import sys

TRACK = """
import hashlib
import numpy as np
from kinetrack.synth import SceneConfig, render
from kinetrack.tracking import MeanShiftTracker
video = render(SceneConfig(size=(320, 240), n_frames=100, camera="shake", n_objects=3, start_range=(0, 5), object_speed=(1.0, 3.0), noise=2.0, rng=102))
tracker = MeanShiftTracker()
tracker.start(video.frames[0], tuple(video.truth.boxes[0, 0]))
print(hashlib.sha1(np.array([tracker.update(f).box for f in video.frames[1:]]).tobytes()).hexdigest())
"""


def test_mean_shift_tracks_the_same_whether_compiled_ahead_or_on_first_use(tmp_path):
    """With fastmath's "contract", LLVM fused multiply-adds differently in kernels compiled by
    ``kinetrack compile`` and in kernels compiled on first use: the same video gave other tracks."""
    runs = []
    for ahead in (True, False):
        env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / ("ahead" if ahead else "first-use"))}
        if ahead:
            subprocess.run([sys.executable, "-m", "kinetrack", "-q", "compile"], env=env, timeout=600, check=True, capture_output=True)
        done = subprocess.run([sys.executable, "-c", TRACK], capture_output=True, text=True, env=env, timeout=600, check=True)
        runs.append(done.stdout.strip())
    assert runs[0] == runs[1] and len(runs[0]) == 40
