"""Shared pieces of the tests of the experiments' command-line tools: run a script, fail with a
message, and check that bad input exits 2 naming the value with nothing on stdout."""
import subprocess
import sys


def run(script, *args):
    """(exit code, stdout stripped, stderr) of `python3 script args...`."""
    p = subprocess.run([sys.executable, script, *args], capture_output=True, text=True)
    return p.returncode, p.stdout.strip(), p.stderr


def check(cond, what):
    if not cond:
        print(f'FAIL: {what}')
        sys.exit(1)


def check_rejected(script, bad):
    """Each (args, named) of bad: the script exits 2, prints nothing on stdout and names `named` on
    stderr."""
    for args, named in bad:
        rc, out, err = run(script, *args)
        check(rc == 2 and out == '' and named in err,
              f'{args}: exit {rc}, stdout {out!r}, stderr {err!r}; expected exit 2 naming {named!r}')
