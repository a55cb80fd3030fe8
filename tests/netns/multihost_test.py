#!/usr/bin/env python3
"""Several hosts on one machine: activesense across Linux network namespaces.

The API and a learner live in one namespace ("host"), workers in others, each joined by a veth
pair to a bridge in a namespace of its own; nothing changes in the root namespace. The experiment
is submitted over HTTP (the `activesense` CLI, run inside the API's namespace) and its final
weights are compared bit for bit with the same experiment run on one host (loopback). Phases:

  reference  one host, loopback: the weights every other phase must reproduce
  multicast  discovery by multicast across the bridge
  unicast    multicast dropped by the bridge (proved: a multicast probe and a DDS participant with
             the multicast configuration find nothing), then deploy/cyclonedds/unicast.xml through
             --dds-config: the same experiment succeeds with the same weights
  cut        one worker namespace's link goes down mid-experiment: its workers fall silent, their
             leases end, their episodes run elsewhere, every episode is stored once, the weights
             are unchanged; linked up again its workers take work again
  added      workers in a namespace created mid-experiment store episodes in the next batch;
             two experiments of two submitters run side by side on one pool, each with the
             weights it has alone

Needs root and `ip netns`; exits 77 (ctest SKIP_RETURN_CODE) without them. Every process is
killed and every namespace (with its veth ends) deleted on exit, on failure, on SIGTERM and at
the internal deadline; namespaces carry the prefix "asnt-", and a leftover from a crashed run is
removed at the next start. Python 3.11 standard library only.
"""

import argparse
import json
import os
import re
import shutil
import signal
import socket
import sqlite3
import subprocess
import sys
import time
import xml.dom.minidom

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import netns_hosts  # noqa: E402

PREFIX = "asnt"
SUBNET = "10.216.0"
HOSTS = {"api": 1, "w1": 11, "w2": 12, "w3": 13}
NETNS = netns_hosts.Hosts(PREFIX, SUBNET, HOSTS)
UNRESOLVABLE = "learner-9.nowhere.invalid"  # RFC 6761: never resolves
SKIP = 77

# Small experiments (no evaluation phase): each phase well under a minute on 2 loaded cores.
EXPERIMENTS = {
    "a": {"name": "a", "seed": 21, "evaluation": {"enabled": False},
          "training": {"episodes_per_batch": 8, "max_batches": 3, "max_iterations": 8}},
    "b": {"name": "b", "seed": 22, "evaluation": {"enabled": False},
          "training": {"episodes_per_batch": 8, "max_batches": 3, "max_iterations": 8}},
    # Long enough for a link to go down and up again and for workers to join mid-experiment.
    "c": {"name": "c", "seed": 23, "evaluation": {"enabled": False},
          "training": {"episodes_per_batch": 10, "max_batches": 80, "max_iterations": 4}},
    "d": {"name": "d", "seed": 24, "evaluation": {"enabled": False},
          "training": {"episodes_per_batch": 10, "max_batches": 15, "max_iterations": 8}},
    "e": {"name": "e", "seed": 25, "evaluation": {"enabled": False},
          "training": {"episodes_per_batch": 10, "max_batches": 15, "max_iterations": 8}},
}


# The shared module's error is this test's failure: the same handlers catch both.
Failure = netns_hosts.NetnsError


def log(msg):
    print(f"[netns {time.strftime('%H:%M:%S')}] {msg}", flush=True)


def run(args, check=True, env=None, timeout=60):
    p = subprocess.run(args, capture_output=True, text=True, env=env, timeout=timeout)
    if check and p.returncode != 0:
        raise Failure(f"{' '.join(args)}: exit {p.returncode}: {p.stderr.strip()}")
    return p


def ns_name(host):
    return NETNS.ns(host)


def in_ns(host, args):
    return NETNS.argv(host, args)


def address(host):
    return NETNS.address(host)


# ---------------------------------------------------------------------------------------------
# Namespaces (tests/netns/netns_hosts.py, shared with scripts/bench_scale)


def remove_namespaces():
    """Kills every process left in our namespaces, then deletes them (their veth ends go too)."""
    NETNS.remove()


def make_bridge():
    NETNS.add_bridge()


def add_host(host, on_bridge=True):
    """A namespace with lo up and, on the bridge, eth0 at its address."""
    NETNS.add_host(host, on_bridge)


def bridge_ports():
    out = run(["ip", "-n", ns_name("br"), "-o", "link", "show", "master", "br0"]).stdout
    return [line.split(":")[1].strip().split("@")[0] for line in out.splitlines()]


def set_multicast(allowed):
    """Multicast through the bridge on or off. Off: no IGMP snooping (a snooped group would be
    forwarded to its members whatever the flood flag) and no multicast flooding on any port, so
    the bridge forwards no multicast frame at all. (tc classifiers are not in this kernel.)"""
    br = ns_name("br")
    run(["ip", "-n", br, "link", "set", "br0", "type", "bridge",
         "mcast_snooping", "1" if allowed else "0"])
    for port in bridge_ports():
        run(["bridge", "-n", br, "link", "set", "dev", port,
             "mcast_flood", "on" if allowed else "off"])


def set_link(host, up):
    run(["ip", "-n", ns_name("br"), "link", "set", f"v-{host}", "up" if up else "down"])


# The multicast probe: a datagram to Cyclone's default SPDP group and port of our domain, sent
# from one namespace and awaited in another.
PROBE_RECEIVER = r"""
import socket, struct, sys, time
s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
s.bind(("239.255.0.1", int(sys.argv[1])))
s.setsockopt(socket.IPPROTO_IP, socket.IP_ADD_MEMBERSHIP,
             struct.pack("4s4s", socket.inet_aton("239.255.0.1"), socket.inet_aton(sys.argv[2])))
print("ready", flush=True)
s.settimeout(0.2)
got = 0
end = time.time() + float(sys.argv[3])
while time.time() < end:
    try:
        s.recv(100)
        got += 1
    except socket.timeout:
        pass
print(got, flush=True)
"""
PROBE_SENDER = r"""
import socket, sys, time
s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
s.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_IF, socket.inet_aton(sys.argv[2]))
s.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_TTL, 1)
for _ in range(20):
    s.sendto(b"activesense netns probe", ("239.255.0.1", int(sys.argv[1])))
    time.sleep(0.05)
"""


def multicast_probe(port):
    """Datagrams sent by w1 to 239.255.0.1 that the API's namespace received."""
    rx = subprocess.Popen(in_ns("api", [sys.executable, "-c", PROBE_RECEIVER, str(port),
                                        address("api"), "2.5"]),
                          stdout=subprocess.PIPE, text=True)
    try:
        if rx.stdout.readline().strip() != "ready":
            raise Failure("multicast probe receiver did not start")
        run(in_ns("w1", [sys.executable, "-c", PROBE_SENDER, str(port), address("w1")]))
        return int(rx.communicate(timeout=10)[0].strip())
    finally:
        if rx.poll() is None:
            rx.kill()
            rx.wait()


# ---------------------------------------------------------------------------------------------
# Services


class Cluster:
    """The processes of one phase: an API and a learner on one host, workers on others."""

    def __init__(self, args, tag, domain, network):
        self.args = args
        self.tag = tag
        self.domain = str(domain)
        self.network = network  # "lo", "multicast" or "unicast"
        self.dir = os.path.join(args.work_dir, tag)
        os.makedirs(self.dir, exist_ok=True)
        self.procs = []  # (name, Popen, log file)
        self.api_host = None
        self.api_url = None
        self.states = []  # the learners' state directories
        self.logs = {}  # process name -> log file (kept after stop)

    def net(self):
        """(flags, environment) for a service under this phase's discovery."""
        env = {k: v for k, v in os.environ.items() if not k.startswith(("CYCLONEDDS_",
                                                                         "ACTIVESENSE_DDS_"))}
        if self.network == "lo":
            return [], env
        if self.network == "multicast":
            return ["--interface", "eth0"], env
        env["ACTIVESENSE_DDS_INTERFACE"] = "eth0"
        # The API's slot names the API's host, where the API and the learners run; learner slot 0
        # a name that does not resolve (Cyclone logs it and drops only that slot); slots 1-3 keep
        # their Kubernetes defaults, which do not resolve here either.
        env["ACTIVESENSE_DDS_PEER_API"] = address("api")
        env["ACTIVESENSE_DDS_PEER_LEARNER0"] = UNRESOLVABLE
        return ["--dds-config", os.path.abspath(self.args.unicast_xml)], env

    def start(self, host, name, argv):
        flags, env = self.net()
        path = os.path.join(self.dir, name + ".log")
        with open(path, "w") as out:  # the child keeps its own descriptor
            p = subprocess.Popen(in_ns(host, argv + ["--domain", self.domain] + flags),
                                 stdout=out, stderr=subprocess.STDOUT, env=env)
        self.procs.append((name, p, path))
        self.logs[name] = path
        return p

    def start_api_and_learner(self, host, learner_flags=(), learners=1):
        self.api_host = host
        port_file = os.path.join(self.dir, "api.port")
        api = self.start(host, "api", [self.args.api, "--listen", "127.0.0.1:0", "--port-file",
                                       port_file, "--db", os.path.join(self.dir, "results.sqlite")])
        for n in range(learners):
            state = os.path.join(self.dir, f"learner{n}")
            self.states.append(state)
            self.start(host, f"learner{n}", [self.args.learner, "--id", f"learner{n}-{self.tag}",
                                             "--state-dir", state, "--solver-threads", "1",
                                             *learner_flags])
        end = time.time() + 30
        while time.time() < end:
            if os.path.exists(port_file):
                text = open(port_file).read()
                if text.endswith("\n"):
                    self.api_url = f"http://127.0.0.1:{text.strip()}"
                    # The CLI's and this script's requests carry a write token of the database.
                    made = run([self.args.api, "token", "create", "--db",
                                os.path.join(self.dir, "results.sqlite"), "--scope", "write"])
                    self.token = made.stdout.strip()
                    # Policy downloads verify the API's signature (issue #17): its public key.
                    pub = run([self.args.api, "signing-key", "show-public", "--db",
                               os.path.join(self.dir, "results.sqlite")])
                    self.public_key = os.path.join(self.dir, "policy-signing.pub")
                    with open(self.public_key, "w") as f:
                        f.write(pub.stdout)
                    return
            if api.poll() is not None:
                break
            time.sleep(0.05)
        raise Failure(f"activesense-api did not start:\n{self.log('api')}")

    def start_worker(self, host, worker_id):
        self.start(host, worker_id, [self.args.worker, "--id", worker_id])

    def log(self, name):
        if name not in self.logs:
            return ""
        with open(self.logs[name], errors="replace") as f:
            return f.read()[-4000:]

    def check_alive(self):
        for name, p, _ in self.procs:
            if p.poll() is not None:
                raise Failure(f"{name} exited with {p.returncode}:\n{self.log(name)}")

    def stop(self):
        for _, p, _ in self.procs:
            if p.poll() is None:
                p.terminate()
        end = time.time() + 10
        for _, p, _ in self.procs:
            try:
                p.wait(timeout=max(0.1, end - time.time()))
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        self.procs = []

    # HTTP, through the CLI in the API's namespace -------------------------------------------

    def cli(self, args, timeout=60):
        env = dict(os.environ, ACTIVESENSE_API=self.api_url, ACTIVESENSE_TOKEN=self.token,
                   ACTIVESENSE_PUBLIC_KEY=self.public_key)
        return run(in_ns(self.api_host, [self.args.cli] + args), env=env, timeout=timeout)

    def submit(self, key, name):
        path = os.path.join(self.dir, f"{name}.json")
        with open(path, "w") as f:
            json.dump(dict(EXPERIMENTS[key], name=name), f)
        out = self.cli(["submit", path, "--name", name]).stdout.split()
        if not out:
            raise Failure(f"submit printed no id for {name}")
        return out[0]

    def status(self, exp):
        return json.loads(self.cli(["status", exp, "--json"]).stdout)

    def wait_for(self, exp, pred, what, timeout):
        end = time.time() + timeout
        while time.time() < end:
            self.check_alive()
            s = self.status(exp)
            if s.get("state") in ("FAILED", "STOPPED"):
                raise Failure(f"{exp} ended {s.get('state')}: {s.get('error')}")
            if pred(s):
                return s
            if s.get("state") == "SUCCEEDED":
                raise Failure(f"{exp} SUCCEEDED before {what}")
            time.sleep(0.3)
        raise Failure(f"{exp}: timed out waiting for {what}; last status {s}\n"
                      f"learner log:\n{self.log('learner0')}")

    def wait_done(self, exp, timeout):
        return self.wait_for(exp, lambda s: s.get("state") == "SUCCEEDED", "SUCCEEDED", timeout)

    def weights(self, exp):
        path = os.path.join(self.dir, f"policy-{exp}.json")
        self.cli(["policy", exp, "-o", path])
        with open(path) as f:
            return json.load(f)["weights"]

    def http_json(self, route):
        code = ("import sys, urllib.request; req = urllib.request.Request(sys.argv[1], "
                "headers={'Authorization': 'Bearer ' + sys.argv[2]}); "
                "print(urllib.request.urlopen(req, timeout=10).read().decode())")
        out = run(in_ns(self.api_host, [sys.executable, "-c", code, self.api_url + route,
                                        self.token])).stdout
        return json.loads(out)

    def live(self, role="worker"):
        answer = self.http_json("/api/v1/workers")
        workers = answer.get("workers", []) if isinstance(answer, dict) else answer
        return {w["process_id"] for w in workers if w.get("live") and w.get("role") == role}

    def live_workers(self):
        return self.live("worker")

    def episodes_run(self, name):
        """The episodes a stopped worker says it ran (its last log line)."""
        m = re.search(r"stopping after (\d+) episodes", self.log(name))
        return int(m.group(1)) if m else None

    # The learner's store ----------------------------------------------------------------------

    def stored(self, exp):
        """(episode index, worker id) of every stored episode of exp."""
        rows = []
        for state in self.states:
            db = os.path.join(state, "samples.sqlite")
            if not os.path.exists(db):
                continue
            c = sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=10)
            try:
                rows += c.execute("SELECT episode_index, worker_id FROM episodes "
                                  "WHERE experiment_id = ?", (exp,)).fetchall()
            finally:
                c.close()
        return sorted(rows)


def batches_done(s):
    return int(s.get("progress", {}).get("batches_done", 0))


def expect(cond, msg):
    if not cond:
        raise Failure(msg)
    log("ok: " + msg)


def expect_once_each(rows, total, exp):
    indices = [i for i, _ in rows]
    expect(len(indices) == total and sorted(set(indices)) == list(range(total)),
           f"{exp}: every one of {total} episodes stored exactly once "
           f"({len(indices)} rows, {len(set(indices))} distinct)")


def per_host(rows):
    """Stored episodes per worker namespace (worker ids are HOST-N)."""
    counts = {}
    for _, w in rows:
        host = w.split("-")[0]
        counts[host] = counts.get(host, 0) + 1
    return dict(sorted(counts.items()))


def total_episodes(key):
    t = EXPERIMENTS[key]["training"]
    return t["episodes_per_batch"] * t["max_batches"]


# ---------------------------------------------------------------------------------------------
# Phases


def phase_reference(args, domain):
    log("phase reference: API, learner and 2 workers on one host (loopback)")
    c = Cluster(args, "reference", domain, "lo")
    add_host("ref", on_bridge=False)
    try:
        c.start_api_and_learner("ref")
        for i in range(2):
            c.start_worker("ref", f"ref-{i}")
        ids = {k: c.submit(k, f"ref-{k}") for k in EXPERIMENTS}
        weights = {}
        for k, exp in ids.items():
            c.wait_done(exp, 240)
            weights[k] = c.weights(exp)
            expect_once_each(c.stored(exp), total_episodes(k), exp)
        log(f"reference weights: {', '.join(f'{k}: {len(w)} values' for k, w in weights.items())}")
        return weights
    finally:
        c.stop()


def run_one(c, key, name, reference, timeout=180):
    start = time.time()
    exp = c.submit(key, name)
    c.wait_done(exp, timeout)
    rows = c.stored(exp)
    expect_once_each(rows, total_episodes(key), exp)
    log(f"{exp}: {time.time() - start:.1f} s; episodes stored per worker namespace: "
        f"{per_host(rows)}")
    expect(c.weights(exp) == reference[key], f"{exp}: weights equal the single-host run's, bit "
           "for bit")
    return rows


def run_on_both_worker_hosts(c, label, reference, how):
    """The API and a learner on the API's host, two workers on each of w1 and w2; experiment a
    must end with the reference weights and both worker namespaces must have run episodes."""
    c.start_api_and_learner("api")
    for host in ("w1", "w2"):
        for i in range(2):
            c.start_worker(host, f"{host}-{i}")
    hosts = per_host(run_one(c, "a", label, reference))
    expect(hosts.get("w1", 0) > 0 and hosts.get("w2", 0) > 0,
           "both worker namespaces ran episodes" + how)


def phase_multicast(args, domain, reference):
    log("phase multicast: discovery by multicast across the bridge")
    set_multicast(True)
    got = multicast_probe(7400 + 250 * domain)
    expect(got > 0, f"multicast crosses the bridge when allowed (probe: {got} of 20 datagrams)")
    c = Cluster(args, "multicast", domain, "multicast")
    try:
        run_on_both_worker_hosts(c, "mc-a", reference, "")
    finally:
        c.stop()


def phase_no_multicast(args, domain):
    log("phase no-multicast proof: the bridge drops multicast")
    set_multicast(False)
    got = multicast_probe(7400 + 250 * domain)
    expect(got == 0, f"no multicast datagram crosses the bridge (probe: {got} of 20)")
    c = Cluster(args, "nomulticast", domain, "multicast")
    try:
        c.start_api_and_learner("api")
        c.start_worker("w1", "w1-0")
        c.start_worker("api", "api-0")  # the control: on the API's host multicast loops back
        end = time.time() + 8
        seen = set()
        while time.time() < end:
            c.check_alive()
            seen |= c.live_workers()
            time.sleep(0.5)
        expect("api-0" in seen, "the control: the API sees the worker on its own host")
        expect("w1-0" not in seen, "with the multicast configuration the API never sees the "
               f"worker across the bridge in 8 s (workers seen: {sorted(seen)})")
    finally:
        c.stop()


def phase_unicast(args, domain, reference):
    log("phase unicast: deploy/cyclonedds/unicast.xml, multicast dropped by the bridge")
    c = Cluster(args, "unicast", domain, "unicast")
    try:
        run_on_both_worker_hosts(c, "uc-a", reference, " over unicast discovery")
        expect(f"{UNRESOLVABLE}: unknown address" in c.log("w1-0"),
               f"the peer {UNRESOLVABLE} was logged as unknown and the next slot still served")
    finally:
        c.stop()


def wait_until(what, pred, timeout, c):
    start = time.time()
    while time.time() < start + timeout:
        c.check_alive()
        if pred():
            return time.time() - start
        time.sleep(0.2)
    raise Failure(f"timed out after {timeout} s waiting for {what}")


def phase_cut(args, domain, reference):
    log("phase cut: w2's link goes down mid-experiment, then up again")
    c = Cluster(args, "cut", domain, "unicast")
    w2 = {"w2-0", "w2-1"}
    try:
        # One episode per order, a lease far longer than the worker timeout: a lease that ends
        # within seconds ends because its worker fell silent, not at its deadline.
        c.start_api_and_learner("api", ["--episodes-per-order", "1", "--lease-s", "60",
                                        "--worker-timeout-s", "2"])
        # One worker in w1, two in w2: while w2 is cut off the experiment goes on at a third of
        # its pace, so that batches are left for w2 once it is back.
        c.start_worker("w1", "w1-0")
        for i in range(2):
            c.start_worker("w2", f"w2-{i}")
        key = "c"
        per_batch = EXPERIMENTS[key]["training"]["episodes_per_batch"]
        exp = c.submit(key, "cut-c")

        def mid_batch_with_w2():
            # Straight from the store (no HTTP in the way): the batch in progress has work left
            # for every worker and w2 has stored in it, so w2 holds leases in it right now.
            rows = c.stored(exp)
            if not rows:
                return None
            b = rows[-1][0] // per_batch
            in_b = [w for i, w in rows if i // per_batch == b]
            return b if 1 <= len(in_b) <= per_batch - 4 and any(
                w.startswith("w2") for w in in_b) else None

        end = time.time() + 120
        while (cut_in := mid_batch_with_w2()) is None:
            if time.time() > end:
                raise Failure("w2 never stored an episode early in a batch")
            c.check_alive()
            time.sleep(0.01)
        set_link("w2", False)
        cut_time = time.time()
        log(f"w2 cut off in batch {cut_in} ({len(c.stored(exp))} episodes stored)")
        whole = wait_until(f"batch {cut_in} stored whole without w2", lambda: sum(
            1 for i, _ in c.stored(exp) if i // per_batch == cut_in) == per_batch, 50, c)
        expect(whole < 60, f"batch {cut_in} was stored whole {whole:.1f} s after the cut, before "
               "w2's 60 s leases were due: they ended because w2's workers fell silent")
        # w1's worker pauses from here until w2 has stored an episode: otherwise w1 alone can
        # finish the experiment before w2 is back (seen: SUCCEEDED 3.8 s after the link-up, and,
        # with faster episodes, all 80 batches done within the cut), and then the test could not
        # tell a w2 that never rejoins from one that was late.
        w1_worker = next(p for name, p, _ in c.procs if name == "w1-0")
        w1_worker.send_signal(signal.SIGSTOP)
        try:
            gone = wait_until("w2's workers gone for the API", lambda: not c.live_workers() & w2,
                              20, c)
            log(f"ok: w2's workers are gone for the API ({gone:.1f} s after the batch was stored)")
            # Longer than Cyclone's participant lease (10 s): the two sides forget each other and
            # must discover each other again.
            time.sleep(max(0.0, cut_time + 12 - time.time()))
            set_link("w2", True)
            up_at = batches_done(c.status(exp))
            back = wait_until("w2's workers back", lambda: c.live_workers() >= w2, 60, c)
            log(f"w2 linked up again in batch {up_at}; its workers are live again after "
                f"{back:.1f} s (w1's worker paused meanwhile)")
            c.wait_for(exp, lambda s: any(i >= per_batch * up_at and w.startswith("w2")
                                          for i, w in c.stored(exp)),
                       "an episode by w2 after the link came back", 120)
        finally:
            w1_worker.send_signal(signal.SIGCONT)
        c.wait_done(exp, 240)
        rows = c.stored(exp)
        expect_once_each(rows, total_episodes(key), exp)
        after = [(i, w) for i, w in rows if i >= per_batch * up_at]
        log(f"{exp}: episodes stored per worker namespace: {per_host(rows)}; from batch {up_at} "
            f"on: {per_host(after)}")
        expect(per_host(after).get("w2", 0) > 0,
               "w2's workers rejoined and ran episodes of the batches after the link came back")
        expect(c.weights(exp) == reference[key], f"{exp}: weights equal the single-host run's, "
               "bit for bit")
        stored_by = {w: sum(1 for _, x in rows if x == w) for w in sorted(w2)}
        c.stop()
        ran = {w: c.episodes_run(w) for w in sorted(w2)}
        lost = sum(ran[w] - stored_by[w] for w in ran if ran[w] is not None)
        log(f"w2's workers ran {ran} episodes, stored from them: {stored_by}; {lost} of theirs "
            "never reached the store (run while cut off, and run again elsewhere)")
    finally:
        c.stop()


def phase_added(args, domain, reference):
    log("phase added: two experiments, two learners, one pool of workers (w1, then w3 added "
        "mid-experiment)")
    c = Cluster(args, "added", domain, "unicast")
    w3 = {"w3-0", "w3-1"}
    try:
        c.start_api_and_learner("api", ["--episodes-per-order", "1"], learners=2)
        c.start_worker("w1", "w1-0")
        learner_ids = {"learner0-added", "learner1-added"}
        wait_until("both learners live", lambda: c.live("learner") >= learner_ids, 30, c)
        exps = {"d": c.submit("d", "user1-d"), "e": c.submit("e", "user2-e")}
        per_batch = EXPERIMENTS["d"]["training"]["episodes_per_batch"]
        c.wait_for(exps["d"], lambda s: batches_done(s) >= 1, "d's first batch", 120)
        add_host("w3")  # a new host joins the bridge (multicast off on its port too)
        set_multicast(False)
        for i in range(2):
            c.start_worker("w3", f"w3-{i}")
        wait_until("w3's workers live", lambda: c.live_workers() >= w3, 30, c)
        seen_in = {k: batches_done(c.status(e)) for k, e in exps.items()}
        log("w3's workers are live while " +
            ", ".join(f"{e} is in batch {seen_in[k]}" for k, e in exps.items()))
        for k, e in exps.items():
            c.wait_done(e, 240)
        learners = set()
        for k, e in exps.items():
            rows = c.stored(e)
            expect_once_each(rows, total_episodes(k), e)
            learner = c.status(e).get("learner_id")
            learners.add(learner)
            log(f"{e} (run by {learner}): episodes stored per worker namespace: {per_host(rows)}")
            expect(c.weights(e) == reference[k], f"{e}: weights equal its single-host run's, bit "
                   "for bit")
            nxt = seen_in[k] + 1
            if nxt < EXPERIMENTS[k]["training"]["max_batches"]:
                in_next = [w for i, w in rows
                           if per_batch * nxt <= i < per_batch * (nxt + 1) and w.startswith("w3")]
                expect(len(in_next) > 0, f"{e}: the added workers ran {len(in_next)} of the "
                       f"{per_batch} episodes of batch {nxt}, the batch after they were seen")
        log(f"the two experiments ran on {len(learners)} learner(s): {sorted(learners)}")
        # Side by side: each started before the other finished (RFC 3339 UTC, same format).
        spans = [(c.status(e)["started_at"], c.status(e)["finished_at"]) for e in exps.values()]
        expect(spans[0][0] < spans[1][1] and spans[1][0] < spans[0][1],
               f"the two experiments ran at the same time (started, finished: {spans})")
    finally:
        c.stop()


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    for name in ("api", "learner", "worker", "cli"):
        ap.add_argument(f"--{name}", required=True, help=f"the activesense {name} binary")
    ap.add_argument("--unicast-xml", required=True, help="deploy/cyclonedds/unicast.xml")
    ap.add_argument("--work-dir", required=True, help="logs, databases, stores")
    ap.add_argument("--domain", type=int, default=216, help="DDS domain (default 216)")
    ap.add_argument("--deadline-s", type=float, default=840,
                    help="give up (and clean up) after this many seconds (default 840)")
    ap.add_argument("--phases", default="multicast,unicast,cut,added",
                    help="comma-separated phases after the reference (default: all)")
    args = ap.parse_args()
    for name in ("api", "learner", "worker", "cli"):
        if not os.access(getattr(args, name), os.X_OK):
            print(f"not an executable: {getattr(args, name)}", file=sys.stderr)
            return 2
    # Well-formed XML (Cyclone's own parser forgives, e.g., "--" in a comment; Kubernetes tools
    # and editors do not), checked also where the rest must be skipped.
    try:
        xml.dom.minidom.parse(args.unicast_xml)
    except Exception as e:  # expat's errors and OSError alike
        print(f"{args.unicast_xml}: not well-formed XML: {e}", file=sys.stderr)
        return 1
    if os.geteuid() != 0:
        print("SKIP: network namespaces need root", flush=True)
        return SKIP
    try:
        remove_namespaces()  # a crashed run's leftovers
        run(["ip", "netns", "add", ns_name("probe")])
        run(["ip", "netns", "del", ns_name("probe")])
    except (Failure, FileNotFoundError, subprocess.TimeoutExpired) as e:
        print(f"SKIP: ip netns does not work here: {e}", flush=True)
        return SKIP

    def on_signal(signum, _frame):
        raise Failure(f"signal {signum}" if signum != signal.SIGALRM else
                      f"internal deadline of {args.deadline_s:.0f} s passed")

    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGALRM, on_signal)
    signal.setitimer(signal.ITIMER_REAL, args.deadline_s)
    shutil.rmtree(args.work_dir, ignore_errors=True)  # a learner would resume an old store
    os.makedirs(args.work_dir)
    start = time.time()
    try:
        make_bridge()
        for host in ("api", "w1", "w2"):
            add_host(host)
        reference = phase_reference(args, args.domain)
        phases = {"multicast": lambda: phase_multicast(args, args.domain + 1, reference),
                  "unicast": lambda: (phase_no_multicast(args, args.domain + 2),
                                      phase_unicast(args, args.domain + 3, reference)),
                  "cut": lambda: phase_cut(args, args.domain + 1, reference),
                  "added": lambda: phase_added(args, args.domain + 2, reference)}
        for p in filter(None, args.phases.split(",")):
            if p not in phases:
                raise Failure(f"unknown phase {p}")
            phases[p]()
        log(f"PASS in {time.time() - start:.0f} s")
        return 0
    except (Failure, subprocess.TimeoutExpired, OSError) as e:
        log(f"FAIL: {e}")
        log(f"logs: {args.work_dir}")
        return 1
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        try:
            remove_namespaces()
            log("namespaces removed")
        except Failure as e:
            log(f"cleanup: {e}")
            return 1


if __name__ == "__main__":
    sys.exit(main())
