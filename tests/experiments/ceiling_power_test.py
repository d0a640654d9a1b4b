#!/usr/bin/env python3
"""experiments/ceiling_power.py: analytic cases (certain outcomes, equal rates, the smallest N at
which all-against-none passes), values checked by enumeration in docs/results.md's simulated-weight
test, and bad input exiting 2 with nothing on stdout.
  ceiling_power_test.py experiments/ceiling_power.py"""
import os, sys
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from cli_check import check, check_rejected, run  # noqa: E402

script = sys.argv[1]

cases = [
    (('known', '0/20', '20', '1'), 'rate 1: power 1.00'),        # always 20/20 against 0/20
    (('known', '0/20', '20', '0'), 'rate 0: power 0.00'),        # always 0/20: no difference
    (('known', '20/20', '20', '0', '--below'), 'rate 0: power 1.00'),
    (('two', '1', '1', '20'), 'power 0.00'),                     # equal, certain: never different
    (('two', '0', '1', '3'), 'power 0.00'),                      # 3/3 against 0/3: Fisher p 0.1
    (('two', '0', '1', '4'), 'power 1.00'),                      # 4/4 against 0/4: Fisher p 0.029
    (('seeds', '0', '1'), '4 runs per arm'),
    (('known', '1/20', '20', '0.4,0.5,0.65', '--alpha', '0.025'), 'rate 0.4: power 0.58\nrate 0.5: power 0.87\nrate 0.65: power 0.99'),
    (('known', '13/20', '20', '0.2,0.3,0.4', '--alpha', '0.025', '--below'), 'rate 0.2: power 0.80\nrate 0.3: power 0.42\nrate 0.4: power 0.13'),
    (('two', '0.35', '0.7', '20'), 'power 0.47'),
]
for args, expected in cases:
    rc, out, err = run(script, *args)
    check((rc, out) == (0, expected), f'{args}: got {rc} {out!r} {err!r}, expected {expected!r}')
# The options may come before the command too.
for args, expected in [(('--alpha', '0.025', '--below', 'known', '13/20', '20', '0.2'), 'rate 0.2: power 0.80'),
                       (('--power', '0.9', 'seeds', '0.3', '0.6'), '61 runs per arm')]:
    rc, out, err = run(script, *args)
    check((rc, out) == (0, expected), f'{args}: got {rc} {out!r} {err!r}, expected {expected!r}')
rc, out, _ = run(script, 'two', '0.5', '0.5', '20')
check(rc == 0 and float(out.split()[1]) <= 0.025, f'equal rates: power {out!r} above alpha / 2')

bad = [(('known', '21/20', '20', '0.5'), "K/M: '21/20'"), (('two', '1.5', '0.5', '20'), "P0: '1.5'"),
       (('known', '1/20', '0', '0.5'), "N: '0'"), (('known', '1/20', '20', '0.5,x'), "'x'"),
       (('seeds', '0.5', '0.4'), 'P1 0.4'), (('two', '0.1', '0.5', '20', '--alpha', '0'), "--alpha: '0'"),
       (('seeds', '0.1', '0.5', '--power', '1'), "--power: '1'"), (('power', '1'), "'power'"),
       (('two', '0.1', '0.5', '20', '--alfa', '0.1'), 'unrecognized arguments: --alfa'),
       (('two', '0.1', '0.5', '20', '--alph', '0.1'), 'unrecognized arguments: --alph'),  # no abbreviations
       (('two', '0.1', '0.5', '20', '--alpha', '0.1', '--alpha', '0.2'), '--alpha is given twice'),
       (('--alpha', '0.1', 'two', '0.1', '0.5', '20', '--alpha', '0.2'), '--alpha is given twice'),
       (('two', '0.1', '0.5', '20', '--power', '0.9'), '--power is an option of seeds'),
       (('--below', 'two', '0.1', '0.5', '20'), '--below is an option of known'),
       ((), 'required: known|two|seeds')]
check_rejected(script, bad)
print('ceiling_power_test: ok')
