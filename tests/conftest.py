"""Shared pytest configuration.

Property tests draw random examples; in CI (``CI`` set) hypothesis runs derandomized so that a
run is reproducible and a red CI can be re-run locally with the same examples.

Signals: a shell starts a background job (``cmd &``, ``nohup``, a CI runner's non-interactive
shell) with SIGINT and SIGQUIT ignored, Python then leaves SIGINT ignored instead of installing
its ``KeyboardInterrupt`` handler, and every child the suite starts inherits the ignore (exec
keeps SIG_IGN). The suite's tests of Ctrl-C paths assume the disposition a terminal gives, so
the suite starts from that one, however it was launched: Python's SIGINT handler and SIGQUIT's
default action. (Without this, ``test_signals``' SIGINT test and the runtime's handler test failed
on every run started in the background.)
"""

import os
import signal

from hypothesis import settings

settings.register_profile("ci", derandomize=True, print_blob=True)
if os.environ.get("CI"):
    settings.load_profile("ci")

if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)
if hasattr(signal, "SIGQUIT") and signal.getsignal(signal.SIGQUIT) is signal.SIG_IGN:
    signal.signal(signal.SIGQUIT, signal.SIG_DFL)
