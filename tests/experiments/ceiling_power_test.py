#!/usr/bin/env python3
"""experiments/ceiling_power.py: analytic cases (certain outcomes, equal rates, the smallest N at
which all-against-none passes), values checked by enumeration in docs/results.md's simulated-weight
test, and bad input exiting 2 with nothing on stdout.
  ceiling_power_test.py experiments/ceiling_power.py"""
import subprocess, sys

script = sys.argv[1]


def run(*args):
    p = subprocess.run([sys.executable, script, *args], capture_output=True, text=True)
    return p.returncode, p.stdout.strip(), p.stderr


def check(cond, what):
    if not cond:
        print(f'FAIL: {what}')
        sys.exit(1)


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
    rc, out, err = run(*args)
    check((rc, out) == (0, expected), f'{args}: got {rc} {out!r} {err!r}, expected {expected!r}')
rc, out, _ = run('two', '0.5', '0.5', '20')
check(rc == 0 and float(out.split()[1]) <= 0.025, f'equal rates: power {out!r} above alpha / 2')

bad = [(('known', '21/20', '20', '0.5'), '21/20'), (('two', '1.5', '0.5', '20'), 'P0 1.5'),
       (('seeds', '0.5', '0.4'), 'P1 0.4'), (('two', '0.1', '0.5', '20', '--alpha', '0'), '--alpha 0'),
       (('seeds', '0.1', '0.5', '--power', '1'), '--power 1'), (('power', '1'), "'power 1'"),
       (('two', '0.1', '0.5', '20', '--alfa', '0.1'), "'--alfa'"), ((), 'no command')]
for args, named in bad:
    rc, out, err = run(*args)
    check(rc == 2 and out == '' and named in err, f'{args}: exit {rc}, stdout {out!r}, stderr {err!r}; expected exit 2 naming {named!r}')
print('ceiling_power_test: ok')
