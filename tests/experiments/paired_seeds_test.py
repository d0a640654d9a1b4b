#!/usr/bin/env python3
"""experiments/paired_seeds.py: win counts, ties, half means and the exact sign test on a known
table, a label holding ':', a diverged (absent) run dropping its seed, and bad input exiting 2
naming the value with nothing on stdout.
  paired_seeds_test.py experiments/paired_seeds.py"""
import os, sys, tempfile
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from cli_check import check, check_rejected, run  # noqa: E402

script = sys.argv[1]
with tempfile.TemporaryDirectory() as t:
    path = os.path.join(t, 'per_run_metrics.csv')
    # a - b by seed: -1, -2, 0, +3 (seeds 0-3), then seeds 4-9 all -1; rs has no seed 9.
    a = [1, 1, 5, 9, 0, 0, 0, 0, 0, 0]
    b = [2, 3, 5, 6, 1, 1, 1, 1, 1, 1]
    with open(path, 'w') as f:
        f.write('strategy,seed,auc,last20\n')
        for s in range(10):
            f.write(f'a,{s},{a[s]},{s}\nb,{s},{b[s]},0\n')
            if s < 9:
                f.write(f'random-stop:mean=1.5,{s},{b[s]},0\n')
    rc, out, err = run(script, path, '--pairs', 'a:b', '--split', '4')
    # 10 seeds: a > b on seed 3 only, a tie on seed 2: 8 lower, 1 tie, 1 higher.
    # mean (-1 - 2 + 0 + 3 - 6) / 10 = -0.6; seeds < 4: 0.0; seeds >= 4: -1.0.
    # sign test: n 9, k 1: 2 (1 + 9) / 512 = 0.0390625.
    check(rc == 0 and '| a - b | 10 | 8 | 1 | 1 | -0.6 | 0.0 | -1.0 | 0.039 |' in out, f'a:b: {rc} {out!r} {err!r}')
    rc, out, err = run(script, path, '--pairs', 'a:random-stop:mean=1.5')
    # seed 9 absent from the random stop: 9 seeds, 7 lower, mean -5 / 9; sign test 2 (1 + 8) / 256.
    check(rc == 0 and '| a - random-stop:mean=1.5 | 9 | 7 | 1 | 1 | -0.6 | 0.07 |' in out,
          f'label with ":": {rc} {out!r} {err!r}')
    rc, out, err = run(script, path, '--pairs', 'b:b', '--metric', 'last20')
    check(rc == 0 and '| b - b | 10 | 0 | 10 | 0 | 0.0 | 1 |' in out, f'all ties: {rc} {out!r} {err!r}')
    rc, out, err = run(script, path, '--pairs', 'a:b', '--metric', 'last20')
    # last20: a = seed, b = 0: seed 0 ties, 9 higher; p = 2 / 512.
    check(rc == 0 and '| a - b | 10 | 0 | 1 | 9 | 4.5 | 0.0039 |' in out, f'last20: {rc} {out!r} {err!r}')
    nan = os.path.join(t, 'nan.csv')
    open(nan, 'w').write('strategy,seed,auc\na,0,nan\nb,0,1\n')
    twice = os.path.join(t, 'twice.csv')
    open(twice, 'w').write('strategy,seed,auc\na,0,1\na,0,2\nb,0,1\n')
    apart = os.path.join(t, 'apart.csv')
    open(apart, 'w').write('strategy,seed,auc\na,0,1\nb,1,1\n')
    check_rejected(script, [((path, '--pairs', 'a:c'), "'a:c'"), ((path, '--pairs', 'ab'), "'ab'"),
                            ((path, '--pairs', 'a:b', '--metric', 'auc2'), 'auc2'),
                            ((path, '--pairs', 'a:b', '--split', '0'), "'0'"),
                            ((nan, '--pairs', 'a:b'), 'nan'), ((twice, '--pairs', 'a:b'), 'seed 0 twice'),
                            ((apart, '--pairs', 'a:b'), "'a:b' has no seed"),
                            ((os.path.join(t, 'nosuch.csv'), '--pairs', 'a:b'), 'nosuch.csv'),
                            ((path, '--pairs', 'a:b', '--pairs', 'a:b'), '--pairs is given twice')])
print('paired_seeds_test: ok')
