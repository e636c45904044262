"""Speed of the lab-track simulator, measured side by side in one run.

Run with ``make bench`` (or ``.venv/bin/python benchmarks/bench_simulator.py``).
Prints, for this machine, now:

* the fast kernel's time per 720 s run (Table 2 and the sweep's extremes);
* the reference kernel's time on the same runs, and the ratio;
* runs per second for a 1,080-run sweep on one thread and on all cores, and the
  compute time of the whole ``reproduce`` study (140 runs);
* the first-call latency of a fresh process, with the on-disk kernel cache and
  with an empty one (what the cache saves).

Targets (issue 2, 2-core machine, after warm-up): <= 2 ms per run, >= 100x the
reference kernel, the reproduction sweep (>= 135 runs) in <= 1 s of compute.
Timings are medians of repeats; the machine is shared, so the kernels are timed in
interleaved rounds and the ratio is the median of the rounds' ratios.
"""

import os
import statistics
import subprocess
import sys
import tempfile
import time

from corrugation.model import kernels
from corrugation.model.parameters import TrackParameters
from corrugation.model.reproduction import FREQUENCIES_HZ, SPEEDS_RPM, reproduce
from corrugation.model.sweep import run_sweep, sweep_parameters
from corrugation.model.track import initial_profile_m

FRESH_PROCESS = (
    "import time; t0 = time.perf_counter();"
    "from corrugation.model.track import simulate;"
    "from corrugation.model.parameters import TrackParameters;"
    "t1 = time.perf_counter(); simulate(TrackParameters(duration_s=10.0));"
    "t2 = time.perf_counter(); print(t1 - t0, t2 - t1)"
)


def median_time(function, repeats):
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def fresh_process(cache_dir=None):
    env = dict(os.environ)
    if cache_dir:
        env["NUMBA_CACHE_DIR"] = cache_dir
    start = time.perf_counter()
    out = subprocess.run([sys.executable, "-c", FRESH_PROCESS], env=env, check=True,
                         capture_output=True, text=True).stdout.split()
    return time.perf_counter() - start, float(out[0]), float(out[1])


def verdict(ok):
    return "meets target" if ok else "MISSES target"


def main():
    cases = [("Table 2: 12 rpm, 2.52 Hz", TrackParameters()),
             ("9 rpm, 1.4 Hz", TrackParameters.from_frequency(1.4, rpm=9.0)),
             ("15 rpm, 5.63 Hz", TrackParameters.from_frequency(5.63, rpm=15.0))]
    z0s = [initial_profile_m(p) for _, p in cases]
    kernels.simulate_track_fast(z0s[0], cases[0][1])  # load or compile once

    print("Per 720 s run (median)")
    print(f"  {'case':<26} {'fast [ms]':>10} {'reference [ms]':>15} {'ratio':>8}")
    ratios, fast_times = [], []
    for (name, params), z0 in zip(cases, z0s):
        # Interleaved rounds, so both kernels see the same state of a shared machine;
        # the ratio is the median of the rounds' ratios.
        rounds = []
        for _ in range(7):
            fast = median_time(lambda: kernels.simulate_track_fast(z0, params), 15)
            ref = median_time(lambda: kernels.simulate_track_reference(z0, params), 1)
            rounds.append((fast, ref, ref / fast))
        fast, ref, ratio = (statistics.median(x) for x in zip(*rounds))
        ratios.append(ratio)
        fast_times.append(fast)
        print(f"  {name:<26} {fast * 1e3:>10.3f} {ref * 1e3:>15.1f} {ratio:>7.0f}x")
    print(f"  slowest fast run {max(fast_times) * 1e3:.3f} ms: "
          f"{verdict(max(fast_times) <= 2e-3)} (<= 2 ms)")
    print(f"  smallest ratio {min(ratios):.0f}x: {verdict(min(ratios) >= 100)} (>= 100x)")

    # Long enough (about a second) for a steady rate on a shared machine.
    sweep = sweep_parameters(rpm=SPEEDS_RPM, frequency_hz=FREQUENCIES_HZ, seed=range(40))
    run_sweep(sweep[:4])
    cores = os.cpu_count() or 1
    print(f"Batch sweep: {len(sweep)} runs of 720 s, simulated and summarised")
    rates = {}
    for workers in sorted({1, cores}):
        seconds = median_time(lambda: run_sweep(sweep, workers=workers), 3)
        rates[workers] = len(sweep) / seconds
        print(f"  {workers} thread(s): {seconds:.3f} s, {rates[workers]:.0f} runs/s")
    if cores > 1:
        print(f"  scaling on {cores} cores: {rates[cores] / rates[1]:.2f}x")
    study = median_time(lambda: reproduce(seeds=5), 3)
    print(f"  whole reproduce study (140 runs with the threshold runs): {study:.3f} s: "
          f"{verdict(study <= 1.0)} (<= 1 s)")

    print("First call in a fresh process (import, then a 10 s run)")
    warm = [fresh_process() for _ in range(3)]
    with tempfile.TemporaryDirectory() as empty:
        cold = fresh_process(empty)
    warm_total, warm_import, warm_call = (statistics.median(x) for x in zip(*warm))
    print(f"  kernel cache on disk: {warm_total:.2f} s in all "
          f"(import {warm_import:.2f} s, first call {warm_call * 1e3:.0f} ms)")
    print(f"  empty cache (compiles): {cold[0]:.2f} s in all "
          f"(import {cold[1]:.2f} s, first call {cold[2] * 1e3:.0f} ms)")
    print(f"  the cache saves {cold[2] / warm_call:.0f}x on the first call")


if __name__ == "__main__":
    main()
