#!/usr/bin/env python3
"""Crash safety of activesense-api (issue #17): the real API process on a real SQLite file is
killed with SIGKILL during a burst of submissions, ROUNDS times (default 20), at a seeded random
moment, while a learner and a worker (DDS domain given, loopback) run the experiments so that
batches, policies and evaluations are being written too. After each kill, before the restart, the
file is checked as the kill left it: PRAGMA integrity_check and foreign_key_check are ok, and no
half-written row exists (every stored JSON parses, every blob matches its sha256, every batch has
its policy version, which the API writes in the same transaction). After each restart every
submission the API acknowledged (2xx) is there, under the id it answered, with its submission_id.

usage: crash_safety_test.py --api BIN --learner BIN --worker BIN --domain N [--rounds 20] [--seed 1]
Run it inside `unshare -n` (its own loopback) when other DDS tests run on the machine.
"""

import argparse
import hashlib
import http.client
import json
import os
import random
import signal
import sqlite3
import subprocess
import sys
import tempfile
import threading
import time

HEADERS = {"Content-Type": "application/json"}  # the one place a client's headers are set


def request(port, method, path, body=None, timeout=10):
    """One request on a fresh connection: (status, parsed JSON or None)."""
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=timeout)
    try:
        data = None if body is None else json.dumps(body).encode()
        conn.request(method, path, body=data, headers=HEADERS)
        res = conn.getresponse()
        raw = res.read()
        try:
            return res.status, json.loads(raw) if raw else None
        except ValueError:
            return res.status, None
    finally:
        conn.close()


class Api:
    def __init__(self, binary, db, domain, workdir):
        self.port_file = os.path.join(workdir, "api.port")
        if os.path.exists(self.port_file):
            os.unlink(self.port_file)
        self.log = open(os.path.join(workdir, "api.log"), "ab")
        self.proc = subprocess.Popen(
            [binary, "--listen", "127.0.0.1:0", "--port-file", self.port_file, "--db", db,
             "--domain", str(domain), "--threads", "8"],
            stdout=self.log, stderr=subprocess.STDOUT)
        deadline = time.monotonic() + 30
        self.port = None
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                raise SystemExit(f"the API exited with {self.proc.returncode} at start")
            try:
                with open(self.port_file) as f:
                    text = f.read().strip()
                if text:
                    self.port = int(text)
                    break
            except OSError:
                pass
            time.sleep(0.02)
        if self.port is None:
            raise SystemExit("the API wrote no port within 30 s")

    def kill9(self):
        os.kill(self.proc.pid, signal.SIGKILL)
        self.proc.wait()
        self.log.close()


def burst(port, round_no, client_no, stop, acknowledged, lock, config, refused):
    """Submissions one after another until the API is gone (or `stop`)."""
    n = 0
    while not stop.is_set():
        sid = f"r{round_no}-c{client_no}-n{n}"
        n += 1
        body = {"submission_id": sid, "name": sid, "config": config}
        try:
            status, answer = request(port, "POST", "/api/v1/experiments", body, timeout=5)
        except (OSError, http.client.HTTPException):
            return  # killed: whatever was not answered was never acknowledged
        if 200 <= status < 300:
            with lock:
                acknowledged[sid] = answer["id"]
        elif status != 503:  # 503: the queue is full, a documented answer to retry
            with lock:
                refused.append(f"submission {sid} answered {status}: {answer}")
            return


def check_file(db):
    """What the kill left on disk. Returns a list of problems (empty: none)."""
    problems = []
    con = sqlite3.connect(f"file:{db}?mode=rw", uri=True)  # rw: recovers the WAL as the API would
    try:
        rows = con.execute("PRAGMA integrity_check;").fetchall()
        if rows != [("ok",)]:
            problems.append(f"integrity_check: {rows[:5]}")
        fk = con.execute("PRAGMA foreign_key_check;").fetchall()
        if fk:
            problems.append(f"foreign_key_check: {fk[:5]}")

        def parses(text):
            try:
                json.loads(text)
                return True
            except (ValueError, TypeError):
                return False

        for eid, config, fingerprint in con.execute(
                "SELECT id, config_json, fingerprint FROM experiments;"):
            if not parses(config) or len(fingerprint) != 64:
                problems.append(f"experiment {eid}: half-written (config or fingerprint)")
        for eid, batch, report in con.execute(
                "SELECT experiment_id, batch, report_json FROM batches;"):
            if not parses(report):
                problems.append(f"batch {eid}/{batch}: report_json does not parse")
        for eid, version, blob, sha in con.execute(
                "SELECT experiment_id, version, bytes, sha256 FROM policies;"):
            data = blob if isinstance(blob, bytes) else str(blob).encode()
            if hashlib.sha256(data).hexdigest() != sha or not parses(data):
                problems.append(f"policy {eid}/v{version}: bytes do not match their sha256")
        for eid, blob, sha in con.execute("SELECT experiment_id, bytes, sha256 FROM warm_starts;"):
            data = blob if isinstance(blob, bytes) else str(blob).encode()
            if hashlib.sha256(data).hexdigest() != sha:
                problems.append(f"warm start {eid}: bytes do not match their sha256")
        for eid, results in con.execute("SELECT experiment_id, results_json FROM evaluations;"):
            if not parses(results):
                problems.append(f"evaluation {eid}: results_json does not parse")
        # A batch and the policy learned after it are one transaction (ResultsDb::store_batch).
        orphans = con.execute(
            "SELECT b.experiment_id, b.batch FROM batches b WHERE NOT EXISTS (SELECT 1 FROM "
            "policies p WHERE p.experiment_id = b.experiment_id AND p.version = b.batch + 1);"
        ).fetchall()
        if orphans:
            problems.append(f"batches without their policy version: {orphans[:5]}")
        counts = {t: con.execute(f"SELECT count(*) FROM {t};").fetchone()[0]
                  for t in ("experiments", "batches", "policies", "evaluations")}
    finally:
        con.close()
    return problems, counts


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--api", required=True)
    p.add_argument("--learner", required=True)
    p.add_argument("--worker", required=True)
    p.add_argument("--domain", type=int, required=True)
    p.add_argument("--rounds", type=int, default=20)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--clients", type=int, default=4)
    a = p.parse_args()
    rng = random.Random(a.seed)
    # Small experiments with a small evaluation phase, so that batches, policies and evaluations
    # land throughout the run.
    config = {"seed": 7, "training": {"episodes_per_batch": 2, "max_batches": 2},
              "evaluation": {"tuning_episodes": 2, "evaluation_episodes": 2,
                             "baselines": ["pointing"], "also": [], "tuning_values": [1.0]}}
    with tempfile.TemporaryDirectory(prefix="activesense-crash-") as work:
        db = os.path.join(work, "results.sqlite")
        # The API refuses requests without a bearer token: a write token made on the database.
        token = subprocess.run([a.api, "token", "create", "--db", db, "--scope", "write"],
                               check=True, capture_output=True, text=True).stdout.strip()
        HEADERS["Authorization"] = "Bearer " + token
        services = [
            subprocess.Popen([a.learner, "--domain", str(a.domain), "--state-dir",
                              os.path.join(work, "learner"), "--id", "crash-learner",
                              "--solver-threads", "1"],
                             stdout=open(os.path.join(work, "learner.log"), "wb"),
                             stderr=subprocess.STDOUT),
            subprocess.Popen([a.worker, "--domain", str(a.domain), "--id", "crash-worker"],
                             stdout=open(os.path.join(work, "worker.log"), "wb"),
                             stderr=subprocess.STDOUT),
        ]
        acknowledged = {}
        lock = threading.Lock()
        failures = []
        try:
            t0 = time.monotonic()
            api = Api(a.api, db, a.domain, work)
            for round_no in range(a.rounds):
                stop = threading.Event()
                clients = [threading.Thread(target=burst, args=(api.port, round_no, c, stop,
                                                                acknowledged, lock, config,
                                                                failures))
                           for c in range(a.clients)]
                for t in clients:
                    t.start()
                time.sleep(rng.uniform(0.05, 1.0))  # the seeded moment of the kill
                api.kill9()
                stop.set()
                for t in clients:
                    t.join()
                problems, counts = check_file(db)
                api = Api(a.api, db, a.domain, work)
                # Every acknowledged submission in the restarted API's file; those of this round
                # (the ones a kill could lose) also through the API itself.
                con = sqlite3.connect(f"file:{db}?mode=ro", uri=True)
                stored = dict(con.execute(
                    "SELECT submission_id, id FROM experiments WHERE submission_id IS NOT NULL;"))
                con.close()
                missing = [(sid, eid, "not in the file") for sid, eid in acknowledged.items()
                           if stored.get(sid) != eid]
                for sid, eid in sorted(acknowledged.items()):
                    if not sid.startswith(f"r{round_no}-"):
                        continue
                    status, row = request(api.port, "GET", f"/api/v1/experiments/{eid}")
                    if status != 200 or row.get("submission_id") != sid:
                        missing.append((sid, eid, status))
                if missing:
                    problems.append(f"acknowledged submissions missing: {missing[:5]}")
                print(f"round {round_no + 1}/{a.rounds} ({time.monotonic() - t0:.1f} s):"
                      f" {len(acknowledged)} acknowledged in all,"
                      f" rows {counts}" + ("" if not problems else f"; PROBLEMS {problems}"),
                      flush=True)
                failures += problems
            api.kill9()
        finally:
            for s in services:
                s.kill()
                s.wait()
        if failures:
            print("FAILED:", *failures, sep="\n  ")
            with open(os.path.join(work, "api.log"), "rb") as f:
                sys.stdout.write(f.read()[-3000:].decode(errors="replace"))
            return 1
        if not acknowledged:
            print("FAILED: no submission was acknowledged: the test tested nothing")
            return 1
        return 0


if __name__ == "__main__":
    sys.exit(main())
