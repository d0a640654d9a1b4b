#!/usr/bin/env python3
"""experiments/matched_horizon.py: the length-weighted mean of a column over the learning steps of
the chosen seeds, divided and rounded; diverged runs and nan episodes left out; bad input exits 2
naming the value, with nothing on stdout.
  matched_horizon_test.py experiments/matched_horizon.py"""
import os, sys, tempfile
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from cli_check import check, check_rejected, run  # noqa: E402

script = sys.argv[1]
header = 'episode,return,length,mean_horizon,mean_sim_trained\n'

with tempfile.TemporaryDirectory() as t:
    def seed(k, rows=None, failed=False):
        d = os.path.join(t, 'arm', f'seed_{k}')
        os.makedirs(d)
        if failed:
            open(os.path.join(d, 'FAILED'), 'w').write('diverged\n')
            return
        with open(os.path.join(d, 'episodes.csv'), 'w') as f:
            f.write(header + ''.join(f'{i},{L},{L},{h},{n}\n' for i, (L, h, n) in enumerate(rows)))
    # seed 0: a warm-up episode (nan), then lengths 10 and 20
    seed(0, [(5, 'nan', 'nan'), (10, 1.0, 16), (20, 3.0, 32)])
    seed(1, failed=True)
    seed(2, [(30, 2.0, 8)])
    arm = os.path.join(t, 'arm')

    rc, out, err = run(script, arm, '1', '20')
    check((rc, out) == (0, '2.33'), f'seed 0 mean_horizon: got {rc} {out!r}, expected 2.33 = (10 + 60) / 30')
    check('seeds 0' in err, f'the source line said {err!r}')
    rc, out, err = run(script, arm, '1', '1', '--column', 'mean_sim_trained', '--divide', '32')
    check((rc, out) == (0, '0.83'), f'seed 0 mean_sim_trained / 32: got {rc} {out!r}, expected 0.83 = 800 / 30 / 32')
    check('mean_sim_trained / 32 from seeds 0' in err, f'the source line said {err!r}')
    rc, out, err = run(script, arm, '3', '20')
    check((rc, out) == (0, '2.17'), f'seeds 0-2: got {rc} {out!r}, expected 2.17 = (70 + 60) / 60')
    check('diverged, left out: 1' in err, f'the diverged seed was not named: {err!r}')
    rc, out, err = run(script, arm, '2', '20', '--first-seed', '1')
    check((rc, out) == (0, '2.00'), f'seeds 1-2: got {rc} {out!r}, expected 2.00 (seed 2 only)')

    bad = [((arm, '4', '20'), 'seed 3'),                       # a run neither complete nor failed
           ((arm, '1', '2'), '(0, 2)'),                        # m outside (0, CAP)
           ((arm, '1', '20', '--column', 'novelty'), "'novelty'"),
           ((arm, '1', '20', '--divide', '0'), "--divide: '0'"),
           ((arm, '1', '20', '--divide', 'inf'), "--divide: 'inf'"),
           ((arm, '1', '20', '--first-seed', '-1'), "--first-seed: '-1'"),
           ((arm, '0', '20'), "SEEDS: '0'"),
           ((arm, '1', '20', '--frist-seed', '1'), '--frist-seed'),
           ((arm, '1', '20', '--div', '2'), 'unrecognized arguments: --div'),  # no abbreviations
           ((arm, '1', '20', '--divide', '2', '--divide', '4'), '--divide is given twice'),
           ((arm, '1'), 'required: CAP'),
           ((os.path.join(t, 'arm', 'seed_1'), '1', '20'), 'seed 0')]  # a folder without runs
    check_rejected(script, bad)
    # A data error is not a usage error: one line naming the problem, no usage banner.
    rc, out, err = run(script, arm, '1', '2')
    check(err.startswith('matched_horizon: m = 2.33 is outside (0, 2)') and 'usage' not in err, f'the data error said {err!r}')
print('matched_horizon_test: ok')
