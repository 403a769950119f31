#!/usr/bin/env python3
"""The protocol-only worker of bench_external: calibench.worker.serve around a method that
returns T_init, so that a trial's time is the protocol's overhead alone."""
from calibench.worker import serve

serve(lambda frame, T_init, context: T_init, name="identity-worker", version="1")
