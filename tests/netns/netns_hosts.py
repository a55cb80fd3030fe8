"""Hosts as Linux network namespaces on one machine: each namespace has lo up and, on a bridge
(itself in a namespace of its own), eth0 at SUBNET.N; nothing changes in the root namespace.
Every namespace carries the prefix, so a leftover of a crashed run is found and removed.
The same layout as tests/netns/multihost_test.py, for scripts that need it (scripts/bench_scale).
Needs root and `ip netns`. Python 3.11 standard library only.
"""

import os
import shutil
import signal
import subprocess


class NetnsError(Exception):
    pass


def available():
    """Why namespaces cannot be made here, or None."""
    if os.geteuid() != 0:
        return "not root"
    if shutil.which("ip") is None:
        return "no `ip` (apt-get install iproute2)"
    return None


def _run(args, check=True):
    p = subprocess.run(args, capture_output=True, text=True, timeout=60)
    if check and p.returncode != 0:
        raise NetnsError(f"{' '.join(args)}: exit {p.returncode}: {p.stderr.strip()}")
    return p


class Hosts:
    """Namespaces PREFIX-HOST joined by a bridge; hosts maps a name to its last address byte."""

    def __init__(self, prefix, subnet, hosts):
        self.prefix, self.subnet, self.hosts = prefix, subnet, dict(hosts)

    def ns(self, host):
        return f"{self.prefix}-{host}"

    def address(self, host):
        return f"{self.subnet}.{self.hosts[host]}"

    def argv(self, host, args):
        """args run in HOST's namespace (`ip netns exec` execs them: the pid is the program's)."""
        return ["ip", "netns", "exec", self.ns(host)] + list(args)

    def ours(self):
        out = _run(["ip", "netns", "list"], check=False).stdout
        return [line.split()[0] for line in out.splitlines()
                if line.split() and line.split()[0].startswith(self.prefix + "-")]

    def remove(self):
        """Kills every process left in our namespaces, then deletes them (their veths go too)."""
        for ns in self.ours():
            for pid in _run(["ip", "netns", "pids", ns], check=False).stdout.split():
                try:
                    os.kill(int(pid), signal.SIGKILL)
                except (ProcessLookupError, ValueError):
                    pass
            _run(["ip", "netns", "del", ns], check=False)
        left = self.ours()
        if left:
            raise NetnsError(f"namespaces left behind: {left}")

    def add_bridge(self):
        br = self.ns("br")
        _run(["ip", "netns", "add", br])
        _run(["ip", "-n", br, "link", "set", "lo", "up"])
        _run(["ip", "-n", br, "link", "add", "br0", "type", "bridge"])
        _run(["ip", "-n", br, "link", "set", "br0", "up"])

    def add_host(self, host, on_bridge=True):
        """A namespace with lo up and, on the bridge, eth0 at its address (veth v-HOST in the
        bridge's namespace)."""
        ns = self.ns(host)
        _run(["ip", "netns", "add", ns])
        _run(["ip", "-n", ns, "link", "set", "lo", "up"])
        if not on_bridge:
            return
        br = self.ns("br")
        _run(["ip", "-n", br, "link", "add", f"v-{host}", "type", "veth", "peer", "name", "eth0",
              "netns", ns])
        _run(["ip", "-n", br, "link", "set", f"v-{host}", "master", "br0", "up"])
        _run(["ip", "-n", ns, "addr", "add", f"{self.address(host)}/24", "dev", "eth0"])
        _run(["ip", "-n", ns, "link", "set", "eth0", "up"])

    def create(self):
        """The bridge and every host on it (a leftover of an earlier run removed first)."""
        self.remove()
        self.add_bridge()
        for host in self.hosts:
            self.add_host(host)
