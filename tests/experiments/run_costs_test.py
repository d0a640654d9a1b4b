#!/usr/bin/env python3
"""experiments/run_costs.py: medians, ranges and ratios on a known table, the seed range
half-open, and bad input exiting 2 naming the value with nothing on stdout.
  run_costs_test.py experiments/run_costs.py"""
import os, sys, tempfile
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from cli_check import check, check_rejected, run  # noqa: E402

script = sys.argv[1]
with tempfile.TemporaryDirectory() as t:
    path = os.path.join(t, 'per_run_metrics.csv')
    with open(path, 'w') as f:
        f.write('strategy,seed,auc,ms_per_env_step\n')
        for seed, (a, b) in enumerate([(1.0, 2.0), (2.0, 6.0), (4.0, 10.0), (9.0, 90.0)]):
            f.write(f'none,{seed},1,{a}\nfixed1,{seed},1,{b}\n')
    rc, out, err = run(script, path)
    # all seeds: none median 3 (2, 4), fixed1 median 8 (6, 10): 2.7x
    check(rc == 0 and '| none | 4 | 3.00 [1.00, 9.00] | 1.0x |' in out and '| fixed1 | 4 | 8.00 [2.00, 90.00] | 2.7x |' in out,
          f'all seeds: {rc} {out!r} {err!r}')
    rc, out, err = run(script, path, '--seeds', '1:3')   # seeds 1 and 2 only
    check(rc == 0 and '| none | 2 | 3.00 [2.00, 4.00] | 1.0x |' in out and '| fixed1 | 2 | 8.00 [6.00, 10.00] | 2.7x |' in out,
          f'seeds 1:3: {rc} {out!r} {err!r}')
    rc, out, err = run(script, path, '--base', 'fixed1', '--seeds', '0:1')
    check(rc == 0 and '| none | 1 | 1.00 [1.00, 1.00] | 0.5x |' in out, f'--base fixed1: {rc} {out!r} {err!r}')
    bad_cols = os.path.join(t, 'bad.csv')
    open(bad_cols, 'w').write('strategy,seed,auc\nnone,0,1\n')
    check_rejected(script, [((path, '--base', 'fixed5'), "--base 'fixed5'"),
                            ((path, '--seeds', '3:3'), "'3:3'"), ((path, '--seeds', '5'), "'5'"),
                            ((path, '--seeds', '9:10'), 'no run'), ((bad_cols,), 'ms_per_env_step'),
                            ((os.path.join(t, 'nosuch.csv'),), 'nosuch.csv'),
                            ((path, '--base', 'a', '--base', 'b'), '--base is given twice')])
print('run_costs_test: ok')
