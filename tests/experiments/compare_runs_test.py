#!/usr/bin/env python3
"""experiments/compare_runs.py: equal folders pass, a changed value or a missing run fails, wall
columns are ignored, and --prefix accepts a shorter run equal to the start of a longer one only.
  compare_runs_test.py experiments/compare_runs.py"""
import os, sys, tempfile
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from cli_check import run  # noqa: E402

script = sys.argv[1]
header = 'episode,return,wall_seconds\n'

def folder(root, name, runs):
    for run, rows in runs.items():
        d = os.path.join(root, name, run)
        os.makedirs(d, exist_ok=True)
        with open(os.path.join(d, 'episodes.csv'), 'w') as f:
            f.write(header + ''.join(f'{i},{r},{w}\n' for i, (r, w) in enumerate(rows)))
    return os.path.join(root, name)

def code(*args):
    return run(script, *args)[0]

with tempfile.TemporaryDirectory() as t:
    long = [(10, 0.1), (20, 0.2), (30, 0.3)]
    a = folder(t, 'a', {'none/seed_0': long})
    b = folder(t, 'b', {'none/seed_0': [(10, 9.0), (20, 9.0), (30, 9.0)]})  # other wall times
    short = folder(t, 'short', {'none/seed_0': long[:2]})
    other = folder(t, 'other', {'none/seed_0': [(10, 0.1), (21, 0.2)]})
    empty = folder(t, 'empty', {'none/seed_0': []})
    missing = folder(t, 'missing', {'fixed1/seed_0': long})
    checks = [((a, b), 0), ((short, a), 1), ((short, a, '--prefix'), 0), ((a, short, '--prefix'), 0),
              ((other, a, '--prefix'), 1), ((empty, a, '--prefix'), 1), ((a, missing), 1), ((a,), 2)]
    bad = [(args, want, got) for args, want in checks if (got := code(*args)) != want]
    for args, want, got in bad:
        print(f'FAIL: compare_runs {[os.path.basename(x) for x in args]} exited {got}, expected {want}')
    sys.exit(1 if bad else print('compare_runs: all checks passed'))
