"""Whether this process can reach a server of its own on 127.0.0.1 (`loopback_ok`; not in a namespace with lo down), and
`NO_LOOPBACK`, the reason the tests that need one are skipped."""

from __future__ import annotations

import functools
import socket


@functools.cache
def loopback_ok() -> bool:
    try:
        with socket.socket() as srv:
            srv.bind(("127.0.0.1", 0))
            srv.listen(1)
            with socket.create_connection(srv.getsockname(), timeout=2):
                return True
    except OSError:
        return False


NO_LOOPBACK = "no usable loopback interface (e.g. `unshare -n` without `ip link set lo up`)"
