"""Argument parsing shared by the experiments' command-line tools: a parser that refuses
abbreviated and repeated options, and argparse types whose errors name the value and the range
expected (argparse adds the argument's name). Plain Python 3, standard library only."""
import argparse
import math


class Once(argparse.Action):
    """An option's value, refused when the option is given twice (a script passing two values is a
    bug, not a choice). An option defined on a parser and its subcommands may be given on either;
    given on both, once_across_commands catches it after parsing. With nargs=0 it is a flag: True
    when given."""

    def __call__(self, parser, namespace, values, option_string=None):
        mark = f"_given_{self.dest}_{id(parser)}"
        if getattr(namespace, mark, False):
            parser.error(f"{option_string} is given twice; expected it once")
        setattr(namespace, mark, True)
        setattr(namespace, self.dest, True if self.nargs == 0 else values)


def once_across_commands(ap, args):
    """Refuses an option of `Once` given both before and after the subcommand."""
    seen = {}
    for name in vars(args):
        if name.startswith("_given_"):
            dest = name[len("_given_"):].rsplit("_", 1)[0]
            seen[dest] = seen.get(dest, 0) + 1
    for dest, n in seen.items():
        if n > 1:
            ap.error(f"--{dest.replace('_', '-')} is given twice; expected it once")


def parser(prog, doc):
    """An ArgumentParser for a tool: its docstring as help, no abbreviated options."""
    return argparse.ArgumentParser(prog=prog, description=doc, allow_abbrev=False,
                                   formatter_class=argparse.RawDescriptionHelpFormatter)


def count(low):
    """A type: an integer >= low."""
    def parse(text):
        try:
            v = int(text)
        except ValueError:
            v = None
        if v is None or v < low:
            raise argparse.ArgumentTypeError(f"'{text}' is not an integer >= {low}")
        return v
    return parse


def real(lo, hi, closed=False):
    """A type: a finite number in (lo, hi), or [lo, hi] when closed; hi may be math.inf."""
    def parse(text):
        try:
            v = float(text)
        except ValueError:
            v = math.nan
        inside = lo <= v <= hi if closed else lo < v < hi
        if not (inside and math.isfinite(v)):
            raise argparse.ArgumentTypeError(
                f"'{text}' is not a finite number in {'[' if closed else '('}{lo:g}, {hi:g}{']' if closed else ')'}")
        return v
    return parse


def int_pair(sep, ok, form):
    """A type: two integers joined by sep (e.g. K/M, LO:HI) for which ok(a, b) holds; the error
    names the value and the form expected."""
    def parse(text):
        a, joined, b = text.partition(sep)
        try:
            a, b = int(a), int(b)
        except ValueError:
            joined = ""
        if not joined or not ok(a, b):
            raise argparse.ArgumentTypeError(f"'{text}' is not {form}")
        return a, b
    return parse
