"""The exit status of every ``dipc`` command: one contract, tabled in README.md.

It lives in the first stage so that every stage's commands can use it (a stage imports only the
stages before it) and it loads nothing.
"""
SUCCESS = 0
#: A check failed, or the run failed: an FMU call, a divergence, a crash, a hang past the time
#: limit, an internal error of the suite.
FAILED = 1
#: Unusable input or usage: a missing or malformed file, an unknown option or variable, a
#: system that cannot be simulated as configured. argparse uses 2 for usage errors too.
UNUSABLE_INPUT = 2
#: Ctrl-C: 128 + SIGINT, as a shell reports it.
INTERRUPTED = 130
