#!/usr/bin/env python3
"""Checks deploy/ against the project: the container build, the compose file, the Kubernetes
manifests and their overlays (container images cannot be built on the project's machines, so the
files are what is tested). Every YAML document must parse and have what its kind needs; every
image, command, flag, port, volume, environment variable and configuration file the files name
must exist in the project and be accepted by the built binaries (their --help, and their flag
parser); the probes' paths are asked of a running activesense-api; the Cyclone configuration in
the ConfigMap must be deploy/cyclonedds/unicast.xml byte for byte; every service runs in the secure
mode (--dds-security-dir on a read-only, not world-readable mount of its own role's Secret; a
worker's on an in-memory emptyDir its init container fills with the pod's own identity from the
workers' Secret, which the worker container does not mount), and is started with
scripts/make-certs' files in the Secret's place; the init container's script is run on such a
Secret and must give a pod its own identity and refuse a pod that has none.

  check_deploy.py --repo DIR --api BIN --learner BIN --worker BIN --cli BIN --domain D
                  [--deploy DIR] [--self-test] [--runtime-dir DIR]

--self-test feeds the checker broken copies of deploy/ (one fault each) and fails unless it names
every fault; --runtime-dir runs deploy/container/collect-runtime on the binaries and starts each
one from that directory alone (in a chroot when run as root). Debian's python3 with python3-yaml
(scripts/setup installs it); the standard library otherwise.
"""
import argparse
import copy
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
import urllib.error
import urllib.request

try:
    import yaml
except ImportError:  # fail, never skip: the check is part of the suite
    print("check_deploy: python3-yaml is missing (run scripts/setup)", file=sys.stderr)
    sys.exit(1)

BINARIES = ("activesense-api", "activesense-learner", "activesense-worker", "activesense")
IMAGE = "activesense"  # the image every manifest runs (deploy/Dockerfile's build command tags it)
# The secure mode: where each service's DDS Security files are mounted, from the Secret of its role.
SECURITY_MOUNT = "/etc/activesense/dds-security"
SECURITY_ROLES = {"activesense-api": "api", "activesense-learner": "learner",
                  "activesense-worker": "worker"}
FLAG_RE = re.compile(r"(?<![\w-])--([a-z][a-z0-9-]*)")
K8S_VAR_RE = re.compile(r"\$\(([A-Za-z_][A-Za-z0-9_]*)\)")
CYCLONE_VAR_RE = re.compile(r"\$\{([A-Za-z_][A-Za-z0-9_]*)")
# Flags whose value is a file the process reads, and flags whose value it writes under.
READ_FILE_FLAGS = {"dds-config", "config", "chart-js"}
WRITE_PATH_FLAGS = {"db": "file", "state-dir": "dir", "port-file": "file"}


def last_line(path, limit=300):
    """The log's last non-empty line (cut to limit), or a word that it is empty."""
    lines = open(path, errors="replace").read().strip().splitlines()
    return lines[-1][:limit] if lines else "(the log is empty)"


def stop_process(proc, timeout_s=30):
    """SIGTERM, then SIGKILL after timeout_s: returns the exit code, or None if it had to be
    killed. Never waits without a bound on a process that ignores SIGTERM."""
    if proc.poll() is not None:
        return proc.returncode
    proc.terminate()
    try:
        return proc.wait(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
        return None


def check_cleanup_helpers():
    """The helpers above on the cases that once raised or hung: an empty log, a process that
    ignores SIGTERM. Returns the number of failures."""
    failures = 0
    with tempfile.TemporaryDirectory(prefix="check-deploy-cleanup-") as tmp:
        empty = os.path.join(tmp, "empty.log")
        open(empty, "w").close()
        ok = last_line(empty) == "(the log is empty)"
        failures += not ok
        print(f"{'ok' if ok else 'FAIL'}: an empty log has a last line to print")
        stubborn = subprocess.Popen([sys.executable, "-c",
                                     "import signal, sys, time\n"
                                     "signal.signal(signal.SIGTERM, signal.SIG_IGN)\n"
                                     "print('up', flush=True)\n"
                                     "time.sleep(120)"], stdout=subprocess.PIPE)
        stubborn.stdout.readline()  # SIGTERM is ignored from here on
        code = stop_process(stubborn, timeout_s=0.5)
        ok = code is None and stubborn.poll() is not None
        failures += not ok
        print(f"{'ok' if ok else 'FAIL'}: a process ignoring SIGTERM is killed, not waited for")
    return failures


class Context:
    """What the checks compare against: the repository, the built binaries and what they say."""

    def __init__(self, repo, binaries, domain):
        self.repo = repo
        self.binaries = binaries  # name -> path
        self.domain = domain
        self._help = {}
        self._parse = {}
        self._started = {}
        self.cyclone_file = None  # set by check_deploy: the file services are started with
        self._api = None
        self._api_dir = None
        self._routes = {}
        self._code = None
        self._certs = None  # scripts/make-certs output, made on first use

    def certs(self):
        """A directory of DDS Security files as scripts/make-certs makes them (one per run)."""
        if self._certs is None:
            self._certs = tempfile.mkdtemp(prefix="check-deploy-certs-")
            # The workers' identities of run_cluster's pods and of a start check's "x0".
            r = subprocess.run(["bash", os.path.join(self.repo, "scripts", "make-certs"),
                                self._certs, "--force", "--workers", "4", "--worker-prefix",
                                "activesense-worker-", "--worker", "x0"],
                               capture_output=True, text=True, timeout=60)
            if r.returncode != 0:
                raise RuntimeError("scripts/make-certs failed: " + r.stderr)
        return self._certs

    def help_text(self, command):
        """The --help of a binary, or of a CLI command (`activesense list`)."""
        key = tuple(command)
        if key not in self._help:
            argv = [self.binaries[command[0]]] + list(command[1:]) + ["--help"]
            r = subprocess.run(argv, capture_output=True, text=True, timeout=30)
            self._help[key] = (r.returncode, r.stdout + r.stderr)
        return self._help[key]

    def parse_check(self, argv):
        """Runs the binary on argv plus --help: the services parse every flag (names, values
        present, --config merged) before they look at --help, so exit 0 means the flags parse."""
        key = tuple(argv)
        if key not in self._parse:
            r = subprocess.run([self.binaries[argv[0]]] + list(argv[1:]) + ["--help"],
                               capture_output=True, text=True, timeout=30)
            self._parse[key] = (r.returncode, (r.stderr or r.stdout).strip())
        return self._parse[key]

    def launch(self, argv, cyclone_file, tmp, log, values=None):
        """Starts a service with argv as its container would, on this machine: container paths
        moved under tmp, the Cyclone file of the deploy/ being checked, our DDS domain, the API
        on a free loopback port (written to tmp/api.port) and every peer on loopback; $(VAR)
        references take values[VAR] (default "x0"). Returns (process, ready text)."""
        values = values or {}
        args = [argv[0]]
        for a in argv[1:]:
            if a.startswith("/etc/activesense/cyclonedds/"):
                a = cyclone_file
            elif a.startswith(SECURITY_MOUNT):
                # The role's files, as its Secret would hold them; a worker's own identity, as
                # its init container picks it by the pod's name.
                if argv[0] == "activesense-worker":
                    a = os.path.join(self.certs(), "workers", values.get("POD_NAME", "x0"))
                else:
                    a = os.path.join(self.certs(), SECURITY_ROLES[argv[0]])
            elif a.startswith(("/var/", "/tmp/", "/data/")):
                a = os.path.join(tmp, a.lstrip("/"))
                os.makedirs(os.path.dirname(a), exist_ok=True)
            args.append(K8S_VAR_RE.sub(lambda m: values.get(m.group(1), "x0"), a))
        pairs = dict(flag_values(argv))
        overrides = [("domain", str(self.domain))]
        if argv[0] == "activesense-api":
            overrides += [("listen", "127.0.0.1:0"), ("port-file", os.path.join(tmp, "api.port"))]
        for flag, value in overrides:
            if flag in pairs:
                args[args.index("--" + flag) + 1] = value
            else:
                args += ["--" + flag, value]
        env = dict(os.environ, ACTIVESENSE_DDS_INTERFACE="lo",
                   **{"ACTIVESENSE_DDS_PEER_" + p: "127.0.0.1"
                      for p in ("API", "LEARNER0", "LEARNER1", "LEARNER2", "LEARNER3")})
        # What each prints once its database or store, DDS domain and endpoints are set up.
        ready = {"activesense-api": "listening on http://", "activesense-learner":
                 "state directory", "activesense-worker": "started on DDS domain"}[argv[0]]
        with open(log, "w") as out:
            proc = subprocess.Popen([self.binaries[args[0]]] + args[1:], cwd=tmp, env=env,
                                    stdout=out, stderr=subprocess.STDOUT)
        return proc, ready

    @staticmethod
    def wait_ready(proc, ready, log, timeout_s=20):
        """None once the log says ready, else why not."""
        deadline = time.monotonic() + timeout_s
        while proc.poll() is None and ready not in open(log).read() and \
                time.monotonic() < deadline:
            time.sleep(0.05)
        if proc.poll() is not None:
            return f"exited at once ({proc.returncode}): " + open(log).read().strip()[-500:]
        if ready not in open(log).read():
            return f"did not say '{ready}' within {timeout_s} s"
        return None

    @staticmethod
    def stop(proc, log):
        """SIGTERM; None on exit 0 within 20 s, else why not."""
        if proc.poll() is not None:
            return f"had exited ({proc.returncode}): " + open(log).read().strip()[-300:]
        proc.terminate()
        try:
            code = proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
            return "did not stop within 20 s of SIGTERM"
        return None if code == 0 else f"exit {code} after SIGTERM: " + \
            open(log).read().strip()[-500:]

    def start_check(self, argv, cyclone_file):
        """Starts the service as its container would (launch): it must get as far as saying it is
        up (flags and values accepted, its database or store open, the DDS domain created with
        that file) and exit 0 on SIGTERM. Returns an error text or None."""
        key = (tuple(K8S_VAR_RE.sub("x0", a) for a in argv), open(cyclone_file, "rb").read()
               if os.path.isfile(cyclone_file) else b"")
        if key in self._started:
            return self._started[key]
        tmp = tempfile.mkdtemp(prefix="check-deploy-run-")
        try:
            log = os.path.join(tmp, "log")
            proc, ready = self.launch(argv, cyclone_file, tmp, log)
            result = self.wait_ready(proc, ready, log)
            if proc.poll() is None:
                stopped = self.stop(proc, log)
                result = result or stopped
            # The learner and the worker name their network; the API says nothing of it.
            if result is None and "dds-config" in dict(flag_values(argv)) and \
                    argv[0] != "activesense-api" and cyclone_file not in open(log).read():
                result = "ran without naming " + cyclone_file + ": " + open(log).read()[-300:]
            self._started[key] = result
            return result
        finally:
            shutil.rmtree(tmp, ignore_errors=True)

    def code_text(self):
        """services/ and common/ sources, for the environment variables the code reads."""
        if self._code is None:
            parts = []
            for top in ("services", "common"):
                for d, _, files in os.walk(os.path.join(self.repo, top)):
                    for f in files:
                        if f.endswith((".cpp", ".hpp", ".h", ".c")):
                            with open(os.path.join(d, f), encoding="utf-8", errors="replace") as fh:
                                parts.append(fh.read())
            self._code = "\n".join(parts)
        return self._code

    def route_status(self, path):
        """The status a running activesense-api answers GET path with (started once)."""
        if path not in self._routes:
            if self._api is None:
                self._start_api()
            url = self._api + path
            try:
                with urllib.request.urlopen(url, timeout=10) as r:
                    self._routes[path] = r.status
            except urllib.error.HTTPError as e:
                self._routes[path] = e.code
        return self._routes[path]

    def _start_api(self):
        self._api_dir = tempfile.mkdtemp(prefix="check-deploy-api-")
        port_file = os.path.join(self._api_dir, "port")
        self._api_proc = subprocess.Popen(
            [self.binaries["activesense-api"], "--listen", "127.0.0.1:0", "--port-file", port_file,
             "--db", os.path.join(self._api_dir, "db.sqlite"), "--domain", str(self.domain)],
            stdout=subprocess.DEVNULL, stderr=open(os.path.join(self._api_dir, "log"), "w"))
        for _ in range(300):
            if os.path.exists(port_file):
                text = open(port_file).read()
                if text.endswith("\n"):
                    self._api = "http://127.0.0.1:" + text.strip()
                    return
            if self._api_proc.poll() is not None:
                break
            time.sleep(0.1)
        raise RuntimeError("activesense-api did not start: " +
                           open(os.path.join(self._api_dir, "log")).read())

    def close(self):
        if self._certs is not None:
            shutil.rmtree(self._certs, ignore_errors=True)
        if self._api is not None or self._api_dir is not None:
            if getattr(self, "_api_proc", None):
                stop_process(self._api_proc)
            shutil.rmtree(self._api_dir, ignore_errors=True)


# ----------------------------------------------------------------------------------------------
# Reading the files


# libyaml's parser when python3-yaml has it (Debian's does): the pure-Python one is 20x slower.
_YAML_BASE = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


class YAML_LOADER(_YAML_BASE):
    """Refuses a mapping with a key twice: PyYAML keeps the last silently, kubectl's parser refuses
    the file (a doubled fsGroup once slipped through)."""

    def construct_mapping(self, node, deep=False):
        seen = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            try:
                duplicate = key in seen
                seen.add(key)
            except TypeError:  # an unhashable key: kubectl's parser decides
                continue
            if duplicate:
                raise yaml.constructor.ConstructorError(
                    "while constructing a mapping", node.start_mark,
                    f"found the key {key!r} twice", key_node.start_mark)
        return super().construct_mapping(node, deep)
_parsed = {}


def load_yaml_file(path, errors):
    """Every document of a YAML file (None documents dropped), or [] with the error noted. Parsed
    once per content; each caller gets its own copy (kustomize edits what it loads)."""
    try:
        with open(path, "rb") as f:
            raw = f.read()
        if raw not in _parsed:
            try:
                _parsed[raw] = [d for d in yaml.load_all(raw.decode("utf-8"), Loader=YAML_LOADER)
                                if d is not None]
            except (yaml.YAMLError, UnicodeDecodeError) as e:
                _parsed[raw] = e
        if isinstance(_parsed[raw], Exception):
            raise _parsed[raw]
        return copy.deepcopy(_parsed[raw])
    except (yaml.YAMLError, UnicodeDecodeError, OSError) as e:
        errors.append(f"{path}: does not parse as YAML: {e}")
        return []


def rel(path, root):
    return os.path.relpath(path, root)


def kustomize(dir_path, deploy, errors, seen=None):
    """The resources a kustomization names (recursively), with its replicas and patches applied
    the way kustomize does for the fields these overlays use. Returns [(source, document)]."""
    seen = seen or set()
    kfile = os.path.join(dir_path, "kustomization.yaml")
    where = rel(kfile, deploy)
    if kfile in seen:
        errors.append(f"{where}: includes itself")
        return []
    seen = seen | {kfile}
    docs = load_yaml_file(kfile, errors)
    if len(docs) != 1 or not isinstance(docs[0], dict):
        errors.append(f"{where}: must be one mapping")
        return []
    k = docs[0]
    if k.get("kind") != "Kustomization":
        errors.append(f"{where}: kind must be Kustomization")
    out = []
    for r in k.get("resources") or []:
        p = os.path.normpath(os.path.join(dir_path, r))
        if os.path.isdir(p):
            if not os.path.isfile(os.path.join(p, "kustomization.yaml")):
                errors.append(f"{where}: resource {r} is a directory without kustomization.yaml")
                continue
            out += kustomize(p, deploy, errors, seen)
        elif os.path.isfile(p):
            out += [(rel(p, deploy), d) for d in load_yaml_file(p, errors)]
        else:
            errors.append(f"{where}: resource {r} does not exist")
    if "namespace" in k:
        for _, d in out:
            if isinstance(d, dict):
                d.setdefault("metadata", {})["namespace"] = k["namespace"]
    for rep in k.get("replicas") or []:
        hits = [d for _, d in out if isinstance(d, dict) and
                d.get("kind") in ("Deployment", "StatefulSet") and
                d.get("metadata", {}).get("name") == rep.get("name")]
        if not hits:
            errors.append(f"{where}: replicas names {rep.get('name')}, which no resource is")
        if not isinstance(rep.get("count"), int) or rep.get("count") < 0:
            errors.append(f"{where}: replicas of {rep.get('name')} must be a count")
        for d in hits:
            d.setdefault("spec", {})["replicas"] = rep.get("count")
    for patch in k.get("patches") or []:
        p = os.path.normpath(os.path.join(dir_path, patch.get("path", "")))
        if not patch.get("path") or not os.path.isfile(p):
            errors.append(f"{where}: patch {patch.get('path')} does not exist")
            continue
        target = patch.get("target") or {}
        body = load_yaml_file(p, errors)
        for b in body:
            kind = target.get("kind", b.get("kind"))
            name = target.get("name", b.get("metadata", {}).get("name"))
            hits = [d for _, d in out if isinstance(d, dict) and d.get("kind") == kind and
                    d.get("metadata", {}).get("name") == name]
            if not hits:
                errors.append(f"{where}: patch {patch['path']} targets {kind}/{name}, "
                              "which no resource is")
            for d in hits:
                merge(d, {key: v for key, v in b.items() if key not in ("apiVersion", "kind")})
    for img in k.get("images") or []:
        if not any(c.get("image", "").split(":")[0] == img.get("name")
                   for _, d in out for c in containers(d)):
            errors.append(f"{where}: images names {img.get('name')}, which no container uses")
    return out


def merge(base, patch):
    """A strategic merge as far as these patches need: mappings merged, anything else replaced."""
    for k, v in patch.items():
        if isinstance(v, dict) and isinstance(base.get(k), dict):
            merge(base[k], v)
        else:
            base[k] = copy.deepcopy(v)


def pod_spec(d):
    if not isinstance(d, dict):
        return None
    if d.get("kind") in ("Deployment", "StatefulSet", "DaemonSet", "Job"):
        return ((d.get("spec") or {}).get("template") or {}).get("spec")
    return None


def containers(d):
    spec = pod_spec(d) or {}
    return list(spec.get("containers") or []) + list(spec.get("initContainers") or [])


# ----------------------------------------------------------------------------------------------
# Commands: binaries, flags, paths


def flag_values(argv):
    """(flag, value) pairs of an argv (value None for a switch or the last flag)."""
    out = []
    i = 1
    while i < len(argv):
        a = argv[i]
        m = re.fullmatch(r"--([a-z][a-z0-9-]*)(=(.*))?", a)
        if m:
            if m.group(2) is not None:
                out.append((m.group(1), m.group(3)))
            elif i + 1 < len(argv) and not argv[i + 1].startswith("--"):
                out.append((m.group(1), argv[i + 1]))
                i += 1
            else:
                out.append((m.group(1), None))
        i += 1
    return out


def check_command(where, argv, env_names, ctx, errors):
    """The binary exists as a built target, every flag is in its --help, and its parser accepts
    the whole command line ($(VAR) references replaced by a plausible value)."""
    if not argv or not all(isinstance(a, str) for a in argv):
        errors.append(f"{where}: command must be a list of strings, got {argv!r}")
        return []
    binary = argv[0]
    if binary not in ctx.binaries:
        errors.append(f"{where}: command {binary} is not one of the built binaries "
                      f"({', '.join(BINARIES)})")
        return []
    help_cmd = [binary] + ([argv[1]] if binary == "activesense" and len(argv) > 1 else [])
    code, text = ctx.help_text(help_cmd)
    if code != 0:
        errors.append(f"{where}: {' '.join(help_cmd)} --help failed ({code}): {text.strip()}")
        return []
    offered = set(FLAG_RE.findall(text))
    pairs = flag_values(argv)
    for flag, _ in pairs:
        if flag not in offered:
            errors.append(f"{where}: {binary} has no flag --{flag} (not in its --help)")
    for a in argv:
        for var in K8S_VAR_RE.findall(a):
            if var not in env_names:
                errors.append(f"{where}: {a} names $({var}), which the container does not set")
    if binary != "activesense":
        concrete = [K8S_VAR_RE.sub("x0", a) for a in argv]
        # Files the process would read exist only inside the container: the parser never opens
        # them before --help, but --config it does, so that one must be a file of ours.
        code, text = ctx.parse_check(concrete)
        if code != 0:
            errors.append(f"{where}: {binary} refuses these flags: {text}")
        elif ctx.cyclone_file is not None:
            problem = ctx.start_check(argv, ctx.cyclone_file)
            if problem:
                errors.append(f"{where}: {binary} started with these flags {problem}")
    return pairs


def mounted_at(path, mounts):
    """The mount holding path (the longest mountPath prefix), or None."""
    best = None
    for m in mounts:
        mp = m.get("mountPath", "").rstrip("/")
        if path == mp or path.startswith(mp + "/"):
            if best is None or len(mp) > len(best.get("mountPath", "").rstrip("/")):
                best = m
    return best


# ----------------------------------------------------------------------------------------------
# Kubernetes


WORKERS_SECRET = "activesense-dds-workers"
WORKERS_MOUNT = "/etc/activesense/dds-workers"


def secret_names(volume):
    """The Secrets a volume shows: one, or those of a projected volume."""
    if "secret" in volume:
        return [volume["secret"].get("secretName")]
    return [(s.get("secret") or {}).get("name")
            for s in (volume.get("projected") or {}).get("sources") or [] if "secret" in s]


def security_dirs(cw, pairs, errors):
    """The container's --dds-security-dir values; none is a fault (the manifests are the secure
    mode)."""
    sec_dirs = [v for f, v in pairs if f == "dds-security-dir"]
    if not sec_dirs:
        errors.append(f"{cw}: runs without --dds-security-dir (the manifests are the secure mode)")
    return sec_dirs


def check_worker_identity(cw, pspec, c, pairs, volumes, errors):
    """A worker's --dds-security-dir is its own identity: an in-memory emptyDir, read-only in the
    worker, that an init container fills from the Secret of every worker's identity (mounted in
    no other container, read-only, not world-readable) by the pod's name."""
    sec_dirs = security_dirs(cw, pairs, errors)
    mounts = c.get("volumeMounts") or []
    for m in mounts:
        if set(secret_names(volumes.get(m.get("name")) or {})) & {WORKERS_SECRET}:
            errors.append(f"{cw}: mounts the Secret {WORKERS_SECRET} itself (every worker's key); "
                          "only the init container may")
    for value in sec_dirs:
        m = mounted_at(value or "", mounts)
        v = (volumes.get(m.get("name")) or {}) if m else {}
        if m is None or "emptyDir" not in v:
            errors.append(f"{cw}: --dds-security-dir {value} is not an emptyDir the init "
                          "container fills")
            continue
        if (v["emptyDir"] or {}).get("medium") != "Memory":
            errors.append(f"{cw}: the identity's emptyDir must be in memory (medium: Memory)")
        if not m.get("readOnly"):
            errors.append(f"{cw}: the identity must be mounted readOnly")
        fillers = [i for i in pspec.get("initContainers") or []
                   if any(im.get("name") == m.get("name") and not im.get("readOnly")
                          for im in i.get("volumeMounts") or [])]
        if not fillers:
            errors.append(f"{cw}: no init container fills --dds-security-dir {value}")
        for i in fillers:
            script = " ".join(list(i.get("command") or []) + [str(a) for a in i.get("args")
                                                                  or []])
            if "POD_NAME" not in script or not any(e.get("name") == "POD_NAME"
                                                   for e in i.get("env") or []):
                errors.append(f"{cw}: init container {i.get('name')} does not pick the identity "
                              "by POD_NAME")
            sources = [(im, volumes.get(im.get("name")) or {}) for im in i.get("volumeMounts")
                       or []]
            secrets = [(im, vol) for im, vol in sources if secret_names(vol)]
            if not any(WORKERS_SECRET in secret_names(vol) for _, vol in secrets):
                errors.append(f"{cw}: init container {i.get('name')} mounts no Secret "
                              f"{WORKERS_SECRET}")
            for im, vol in secrets:
                names = secret_names(vol)
                if any(not (n or "").startswith(WORKERS_SECRET) for n in names):
                    errors.append(f"{cw}: init container {i.get('name')} mounts Secret "
                                  f"{', '.join(map(str, names))}, not the workers' "
                                  f"{WORKERS_SECRET}")
                if not im.get("readOnly"):
                    errors.append(f"{cw}: the Secret {', '.join(map(str, names))} must be "
                                  "mounted readOnly")
                mode = (vol.get("secret") or vol.get("projected") or {}).get("defaultMode", 0o644)
                if not isinstance(mode, int) or mode & 0o007:
                    errors.append(f"{cw}: the Secret {', '.join(map(str, names))} is "
                                  "world-readable (defaultMode must leave others nothing)")


def worker_identity_script(deploy):
    """The base worker's init container script (the one that picks a pod's identity); [] when the
    file does not parse (reported by the YAML checks)."""
    try:
        with open(os.path.join(deploy, "kubernetes", "base", "worker.yaml")) as f:
            docs = list(yaml.safe_load_all(f))
    except (OSError, yaml.YAMLError):
        return []
    for d in docs:
        for i in (pod_spec(d) or {}).get("initContainers") or []:
            if i.get("name") == "identity":
                return list(i.get("command") or []) + [str(a) for a in i.get("args") or []]
    return None


def check_worker_identity_script(deploy, ctx, errors):
    """Runs the init container's script on a Secret laid out as deploy/README.md makes it from
    scripts/make-certs' files: a pod gets its own identity, byte for byte, and a pod without one
    fails with a message naming it."""
    argv = worker_identity_script(deploy)
    if argv is None:
        errors.append("kubernetes/base/worker.yaml: no init container 'identity'")
    if not argv:
        return
    tmp = tempfile.mkdtemp(prefix="check-deploy-identity-")
    try:
        secret = os.path.join(tmp, "secret")
        flat_workers_secret(ctx.certs(), secret)
        for pod, want_ok in (("activesense-worker-1", True), ("activesense-worker-99", False)):
            out = os.path.join(tmp, pod)
            os.makedirs(out)
            script = [a.replace(WORKERS_MOUNT, secret).replace(SECURITY_MOUNT, out) for a in argv]
            # As the pod's unprivileged user where we can (root ignores the files' 0440), and twice:
            # Kubernetes reruns init containers when it recreates a pod's sandbox, and the
            # emptyDir keeps what the first run wrote.
            if os.geteuid() == 0 and shutil.which("setpriv"):
                for root, dirs, files in os.walk(tmp):
                    for n in dirs + files:
                        os.chown(os.path.join(root, n), 65534, 65534)
                os.chown(tmp, 65534, 65534)
                script = ["setpriv", "--reuid=65534", "--regid=65534", "--clear-groups"] + script
            runs = 2 if want_ok else 1
            for _ in range(runs):
                r = subprocess.run(script, env=dict(os.environ, POD_NAME=pod), capture_output=True,
                                   text=True, timeout=30)
                if r.returncode != 0:
                    break
            if want_ok:
                own = os.path.join(ctx.certs(), "workers", pod)
                same = r.returncode == 0 and all(
                    open(os.path.join(out, f), "rb").read() ==
                    open(os.path.join(own, f), "rb").read() for f in sorted(os.listdir(own)))
                if not same or sorted(os.listdir(out)) != sorted(os.listdir(own)):
                    errors.append(f"the worker's init container did not give {pod} its identity, "
                                  f"or failed when run again ({r.returncode}: {r.stderr.strip()})")
            elif r.returncode == 0 or pod not in r.stderr:
                errors.append(f"the worker's init container started {pod}, which has no identity, "
                              f"or did not name it ({r.returncode}: {r.stderr.strip()})")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def flat_workers_secret(certs, out):
    """The Secret activesense-dds-workers as deploy/README.md's commands make it, as files."""
    os.makedirs(out, exist_ok=True)
    workers = os.path.join(certs, "workers")
    for wid in sorted(os.listdir(workers)):
        for f in ("cert.pem", "key.pem", "permissions.p7s"):
            shutil.copyfile(os.path.join(workers, wid, f), os.path.join(out, f"{wid}.{f}"))
    for f in ("identity_ca.pem", "permissions_ca.pem", "governance.p7s"):
        shutil.copyfile(os.path.join(certs, "learner", f), os.path.join(out, f))


def check_manifests(source_docs, label, ctx, image_files, image_user, errors):
    """One set of manifests (the base, or an overlay's result) as kubectl would receive it."""
    objs = {}
    for src, d in source_docs:
        if not isinstance(d, dict):
            errors.append(f"{src}: a document must be a mapping")
            continue
        for field in ("apiVersion", "kind"):
            if not isinstance(d.get(field), str):
                errors.append(f"{src}: a document without {field}")
        name = (d.get("metadata") or {}).get("name")
        if not isinstance(name, str) or not re.fullmatch(r"[a-z0-9]([-a-z0-9.]*[a-z0-9])?", name):
            errors.append(f"{src}: {d.get('kind')} needs metadata.name (a DNS name), got {name!r}")
            continue
        key = (d.get("kind"), name)
        if key in objs:
            errors.append(f"{label}: {d.get('kind')}/{name} is defined twice")
        objs[key] = (src, d)

    def where(src, d):
        return f"{src} ({label}) {d.get('kind')}/{d['metadata']['name']}"

    config_maps = {n: d for (k, n), (_, d) in objs.items() if k == "ConfigMap"}
    pvcs = {n for (k, n) in objs if k == "PersistentVolumeClaim"}
    workloads = [(s, d) for (k, _), (s, d) in objs.items() if k in ("Deployment", "StatefulSet")]
    expected_api = {"Deployment": "apps/v1", "StatefulSet": "apps/v1", "Service": "v1",
                    "ConfigMap": "v1", "PersistentVolumeClaim": "v1",
                    "HorizontalPodAutoscaler": "autoscaling/v2"}
    for (kind, _), (src, d) in objs.items():
        if kind not in expected_api:
            errors.append(f"{where(src, d)}: a kind these checks do not know")
        elif d.get("apiVersion") != expected_api[kind]:
            errors.append(f"{where(src, d)}: apiVersion must be {expected_api[kind]}")

    for src, d in workloads:
        w = where(src, d)
        spec = d.get("spec") or {}
        sel = (spec.get("selector") or {}).get("matchLabels") or {}
        tlabels = ((spec.get("template") or {}).get("metadata") or {}).get("labels") or {}
        if not sel:
            errors.append(f"{w}: spec.selector.matchLabels is missing")
        for k, v in sel.items():
            if tlabels.get(k) != v:
                errors.append(f"{w}: selector {k}={v} does not match the template's labels")
        if not isinstance(spec.get("replicas", 1), int) or spec.get("replicas", 1) < 0:
            errors.append(f"{w}: replicas must be a count")
        pspec = pod_spec(d)
        if not isinstance(pspec, dict) or not pspec.get("containers"):
            errors.append(f"{w}: the pod template has no containers")
            continue
        volumes = {v.get("name"): v for v in pspec.get("volumes") or []}
        claim_templates = {(t.get("metadata") or {}).get("name")
                           for t in spec.get("volumeClaimTemplates") or []}
        if d["kind"] == "StatefulSet":
            svc = objs.get(("Service", spec.get("serviceName")))
            if not svc:
                errors.append(f"{w}: serviceName {spec.get('serviceName')} is no Service here")
            elif (svc[1].get("spec") or {}).get("clusterIP") != "None":
                errors.append(f"{w}: its Service {spec.get('serviceName')} must be headless "
                              "(clusterIP: None) to give each pod a name")
            for t in spec.get("volumeClaimTemplates") or []:
                if not ((t.get("spec") or {}).get("resources") or {}).get("requests", {}).get(
                        "storage"):
                    errors.append(f"{w}: volumeClaimTemplate {t.get('metadata', {}).get('name')} "
                                  "requests no storage")
        for vname, v in volumes.items():
            if "persistentVolumeClaim" in v:
                claim = v["persistentVolumeClaim"].get("claimName")
                if claim not in pvcs:
                    errors.append(f"{w}: volume {vname} claims {claim}, which is no "
                                  "PersistentVolumeClaim here")
            if "configMap" in v and v["configMap"].get("name") not in config_maps:
                errors.append(f"{w}: volume {vname} names ConfigMap {v['configMap'].get('name')}, "
                              "which is not here")
        sc = pspec.get("securityContext") or {}
        if not sc.get("runAsNonRoot") or not isinstance(sc.get("runAsUser"), int) or \
                sc.get("runAsUser") == 0:
            errors.append(f"{w}: must run as a non-root user (runAsNonRoot, runAsUser != 0)")
        elif image_user is not None and sc.get("runAsUser") != image_user:
            errors.append(f"{w}: runAsUser {sc.get('runAsUser')} is not the image's user "
                          f"{image_user} (deploy/Dockerfile)")
        for c in pspec.get("containers") or []:
            cw = f"{w} container {c.get('name')}"
            if not c.get("name") or not c.get("image"):
                errors.append(f"{cw}: needs a name and an image")
            if c.get("image") and c["image"].split(":")[0].split("/")[-1] != IMAGE:
                errors.append(f"{cw}: image {c['image']} is not the one deploy/Dockerfile builds "
                              "(activesense)")
            if not c.get("command"):
                errors.append(f"{cw}: needs a command (the image serves every service)")
                continue
            env = c.get("env") or []
            env_names = [e.get("name") for e in env]
            argv = list(c.get("command") or []) + [str(a) for a in c.get("args") or []]
            pairs = check_command(cw, argv, set(env_names), ctx, errors)
            mounts = c.get("volumeMounts") or []
            for m in mounts:
                if m.get("name") not in volumes and m.get("name") not in claim_templates:
                    errors.append(f"{cw}: volumeMount {m.get('name')} names no volume of the pod")
            # The configuration files it reads are in a mount or in the image; what it writes is
            # on a writable mount (the root filesystem is read-only).
            read_only_root = (c.get("securityContext") or {}).get("readOnlyRootFilesystem")
            mounted_files = set()
            for m in mounts:
                v = volumes.get(m.get("name")) or {}
                if "configMap" in v and v["configMap"].get("name") in config_maps:
                    keys = (config_maps[v["configMap"]["name"]].get("data") or {}).keys()
                    mounted_files |= {m["mountPath"].rstrip("/") + "/" + k for k in keys}
            for flag, value in pairs:
                if flag in READ_FILE_FLAGS and value is not None:
                    if value not in mounted_files and value not in image_files:
                        errors.append(f"{cw}: --{flag} {value} is neither in a mounted ConfigMap "
                                      "nor in the image")
                if flag in WRITE_PATH_FLAGS and value is not None:
                    m = mounted_at(value, mounts)
                    if m is None or m.get("readOnly"):
                        if read_only_root or m is not None:
                            errors.append(f"{cw}: --{flag} {value} is not on a writable volume")
                    elif m.get("name") not in claim_templates and "persistentVolumeClaim" not in \
                            (volumes.get(m.get("name")) or {}):
                        errors.append(f"{cw}: --{flag} {value} is on volume {m.get('name')}, "
                                      "which does not persist")
            # The secure mode: the service's own role's Secret, read-only, and not world-readable
            # (the private key is in it).
            if argv[0] == "activesense-worker":
                check_worker_identity(cw, pspec, c, pairs, volumes, errors)
            elif argv[0] in SECURITY_ROLES:
                secret = "activesense-dds-" + SECURITY_ROLES[argv[0]]
                sec_dirs = security_dirs(cw, pairs, errors)
                for value in sec_dirs:
                    m = mounted_at(value or "", mounts)
                    v = (volumes.get(m.get("name")) or {}) if m else {}
                    if m is None or "secret" not in v:
                        errors.append(f"{cw}: --dds-security-dir {value} is not a mounted Secret")
                        continue
                    name = v["secret"].get("secretName")
                    if name != secret:
                        errors.append(f"{cw}: --dds-security-dir mounts Secret {name}, not its "
                                      f"role's {secret}")
                    if not m.get("readOnly"):
                        errors.append(f"{cw}: the Secret {name} must be mounted readOnly")
                    mode = v["secret"].get("defaultMode", 0o644)
                    if not isinstance(mode, int) or mode & 0o007:
                        errors.append(f"{cw}: the Secret {name} is world-readable "
                                      "(defaultMode must leave others nothing)")
            # Environment variables: read by our code, used in the command line, or expanded by
            # Cyclone inside a configuration file the container reads.
            cyclone_vars = set()
            for flag, value in pairs:
                if flag == "dds-config" and value in mounted_files:
                    cyclone_vars |= set(CYCLONE_VAR_RE.findall(
                        open_mounted(value, mounts, volumes, config_maps)))
            used_in_argv = {v for a in argv for v in K8S_VAR_RE.findall(a)}
            for e in env:
                n = e.get("name")
                if not isinstance(n, str):
                    errors.append(f"{cw}: an env entry without a name")
                    continue
                if "value" not in e and "valueFrom" not in e:
                    errors.append(f"{cw}: env {n} has neither value nor valueFrom")
                if n in used_in_argv or n in cyclone_vars or f'"{n}"' in ctx.code_text():
                    continue
                errors.append(f"{cw}: env {n} is read by nothing (not by the code, the command "
                              "line or the Cyclone configuration it loads)")
            ports = {p.get("name"): p for p in c.get("ports") or []}
            for probe_name in ("readinessProbe", "livenessProbe", "startupProbe"):
                probe = c.get(probe_name)
                if not probe:
                    continue
                hg = probe.get("httpGet")
                if not hg:
                    continue
                port = hg.get("port")
                p = ports.get(port) if isinstance(port, str) else next(
                    (q for q in ports.values() if q.get("containerPort") == port), None)
                if p is None:
                    errors.append(f"{cw}: {probe_name} port {port} is no containerPort")
                    continue
                listen = dict(pairs).get("listen")
                if argv[0] == "activesense-api":
                    lport = int(listen.rsplit(":", 1)[1]) if listen else 8080
                    if p.get("containerPort") != lport:
                        errors.append(f"{cw}: {probe_name} port {p.get('containerPort')} is not "
                                      f"where the API listens ({lport})")
                    if listen and listen.rsplit(":", 1)[0] in ("127.0.0.1", "localhost"):
                        errors.append(f"{cw}: the API listens on loopback only; probes and the "
                                      "Service cannot reach it")
                    status = ctx.route_status(hg.get("path", "/"))
                    if status != 200:
                        errors.append(f"{cw}: {probe_name} path {hg.get('path')} answers "
                                      f"{status}, not 200, from activesense-api")
                else:
                    errors.append(f"{cw}: {probe_name} asks HTTP of {argv[0]}, which serves none")
            if argv[0] == "activesense-api":
                listen = dict(pairs).get("listen")
                lport = int(listen.rsplit(":", 1)[1]) if listen else 8080
                if not any(p.get("containerPort") == lport and p.get("protocol", "TCP") == "TCP"
                           for p in ports.values()):
                    errors.append(f"{cw}: no TCP containerPort {lport}, where the API listens")
            if argv[0] == "activesense-worker":
                res = c.get("resources") or {}
                for part in ("requests", "limits"):
                    if not (res.get(part) or {}).get("cpu"):
                        errors.append(f"{cw}: a worker needs CPU {part}")
            if argv[0] == "activesense-api" and d["kind"] == "Deployment":
                if spec.get("replicas", 1) != 1:
                    errors.append(f"{w}: one API per database: replicas must be 1")
                if (spec.get("strategy") or {}).get("type") != "Recreate":
                    errors.append(f"{w}: the API's database volume is used by one pod at a time: "
                                  "strategy Recreate")

    for (kind, name), (src, d) in objs.items():
        w = where(src, d)
        spec = d.get("spec") or {}
        if kind == "Service":
            sel = spec.get("selector") or {}
            targets = [wd for _, wd in workloads if sel and all(
                ((wd.get("spec") or {}).get("template", {}).get("metadata", {}).get("labels")
                 or {}).get(k) == v for k, v in sel.items())]
            if not targets:
                errors.append(f"{w}: its selector matches no workload's pods")
            # A headless Service may only name a StatefulSet's pods (the workers').
            if not spec.get("ports") and spec.get("clusterIP") != "None":
                errors.append(f"{w}: has no ports")
            for p in spec.get("ports") or []:
                tp = p.get("targetPort", p.get("port"))
                proto = p.get("protocol", "TCP")
                for t in targets:
                    cports = [cp for c in containers(t) for cp in c.get("ports") or []]
                    if not any((cp.get("name") == tp if isinstance(tp, str)
                                else cp.get("containerPort") == tp) and
                               cp.get("protocol", "TCP") == proto for cp in cports):
                        errors.append(f"{w}: port {p.get('name')} targets {tp}/{proto}, which "
                                      f"{t['kind']}/{t['metadata']['name']} does not expose")
        elif kind == "PersistentVolumeClaim":
            if not spec.get("accessModes") or not ((spec.get("resources") or {}).get(
                    "requests") or {}).get("storage"):
                errors.append(f"{w}: needs accessModes and a storage request")
        elif kind == "ConfigMap":
            if not isinstance(d.get("data"), dict) or not d["data"]:
                errors.append(f"{w}: has no data")
        elif kind == "HorizontalPodAutoscaler":
            ref = spec.get("scaleTargetRef") or {}
            target = objs.get((ref.get("kind"), ref.get("name")))
            if not target:
                errors.append(f"{w}: scales {ref.get('kind')}/{ref.get('name')}, which is not here")
            lo, hi = spec.get("minReplicas", 1), spec.get("maxReplicas")
            if not isinstance(hi, int) or not isinstance(lo, int) or not 1 <= lo <= hi:
                errors.append(f"{w}: needs 1 <= minReplicas <= maxReplicas, got {lo}, {hi}")
            for m in spec.get("metrics") or []:
                if m.get("type") == "Resource" and (m.get("resource") or {}).get("name") == "cpu":
                    if target and not all(((c.get("resources") or {}).get("requests") or {}).get(
                            "cpu") for c in containers(target[1])):
                        errors.append(f"{w}: CPU utilisation needs CPU requests on every "
                                      "container it scales")
    return objs


def open_mounted(path, mounts, volumes, config_maps):
    """The text of a file a ConfigMap mount provides at path."""
    for m in mounts:
        v = volumes.get(m.get("name")) or {}
        if "configMap" in v and v["configMap"].get("name") in config_maps:
            prefix = m["mountPath"].rstrip("/") + "/"
            if path.startswith(prefix):
                return (config_maps[v["configMap"]["name"]].get("data") or {}).get(
                    path[len(prefix):], "")
    return ""


def check_cyclone_config(deploy, objs_sets, errors):
    """The ConfigMap's unicast.xml is deploy/cyclonedds/unicast.xml, byte for byte."""
    path = os.path.join(deploy, "cyclonedds", "unicast.xml")
    try:
        with open(path, "rb") as f:
            file_bytes = f.read()
    except OSError as e:
        errors.append(f"cyclonedds/unicast.xml: {e}")
        return
    found = False
    for label, objs in objs_sets:
        for (kind, name), (src, d) in objs.items():
            if kind == "ConfigMap" and "unicast.xml" in (d.get("data") or {}):
                found = True
                embedded = d["data"]["unicast.xml"].encode("utf-8")
                if embedded != file_bytes:
                    at = next((i for i, (a, b) in enumerate(zip(embedded, file_bytes)) if a != b),
                              min(len(embedded), len(file_bytes)))
                    errors.append(f"{src} ({label}) ConfigMap/{name}: unicast.xml differs from "
                                  f"cyclonedds/unicast.xml from byte {at} ({len(embedded)} bytes "
                                  f"against {len(file_bytes)})")
    if not found:
        errors.append("no ConfigMap carries unicast.xml")


# ----------------------------------------------------------------------------------------------
# The Dockerfile and the compose file


def check_dockerfile(deploy, ctx, errors):
    """COPY sources exist (in the build context, the repository's root, or an earlier stage's
    output); the runtime stage runs as a numeric non-root user. Returns (files in the image,
    uid)."""
    path = os.path.join(deploy, "Dockerfile")
    try:
        text = open(path, encoding="utf-8").read()
    except OSError as e:
        errors.append(f"Dockerfile: {e}")
        return set(), None
    lines = re.sub(r"\\\n", " ", text).splitlines()
    stages, image_files, user, last_from = [], set(), None, None
    for n, line in enumerate(lines, 1):
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        word, _, rest = s.partition(" ")
        word = word.upper()
        if word == "FROM":
            m = re.fullmatch(r"(\S+)(\s+AS\s+(\S+))?", rest.strip(), re.IGNORECASE)
            if not m:
                errors.append(f"Dockerfile line {n}: FROM {rest}")
                continue
            if not m.group(1).startswith("debian:12"):
                errors.append(f"Dockerfile line {n}: stage from {m.group(1)}, not Debian 12")
            last_from = m.group(3) or f"stage{len(stages)}"
            stages.append(last_from)
            image_files, user = set(), None
        elif word == "COPY":
            parts = rest.split()
            opts = [p for p in parts if p.startswith("--")]
            args = [p for p in parts if not p.startswith("--")]
            if len(args) < 2:
                errors.append(f"Dockerfile line {n}: COPY needs a source and a destination")
                continue
            src, dest = args[:-1], args[-1]
            frm = next((o.split("=", 1)[1] for o in opts if o.startswith("--from=")), None)
            if frm is not None:
                if frm not in stages[:-1]:
                    errors.append(f"Dockerfile line {n}: COPY --from={frm}, no earlier stage")
            else:
                for s_ in src:
                    if not os.path.exists(os.path.join(ctx.repo, s_)):
                        errors.append(f"Dockerfile line {n}: COPY source {s_} is not in the "
                                      "repository")
            if len(src) == 1:
                image_files.add(dest.rstrip("/") if not dest.endswith("/") else
                                dest + os.path.basename(src[0]))
        elif word == "USER":
            user = rest.strip()
        elif word == "RUN":
            for b in re.findall(r"/build/(services/\S+/activesense[-a-z]*)", rest):
                name = os.path.basename(b)
                if name not in ctx.binaries:
                    errors.append(f"Dockerfile line {n}: {b} is no built binary")
                elif not ctx.binaries[name].endswith(b):
                    errors.append(f"Dockerfile line {n}: {name} is built at "
                                  f"{ctx.binaries[name]}, not at /build/{b}")
            for script in re.findall(r"(?:bash|sh)\s+(\S+)", rest):
                if not script.startswith("/") and not os.path.isfile(os.path.join(ctx.repo,
                                                                                   script)):
                    errors.append(f"Dockerfile line {n}: runs {script}, which is not in the "
                                  "repository")
    # The image name the manifests use is the one the Dockerfile's own build command gives it.
    tags = re.findall(r"docker build .*-t (\S+)", text)
    if not tags:
        errors.append("Dockerfile: its header names no `docker build ... -t IMAGE` command")
    for t in tags:
        if t.split(":")[0] != IMAGE:
            errors.append(f"Dockerfile: builds {t}, but the manifests run {IMAGE}")
    uid = None
    if user is None:
        errors.append("Dockerfile: the runtime stage sets no USER (it would run as root)")
    else:
        m = re.fullmatch(r"(\d+)(:\d+)?", user)
        if not m or int(m.group(1)) == 0:
            errors.append(f"Dockerfile: USER {user} must be a numeric non-root uid")
        else:
            uid = int(m.group(1))
    return image_files, uid


def check_compose(deploy, ctx, image_files, errors):
    path = os.path.join(deploy, "compose.yaml")
    docs = load_yaml_file(path, errors)
    if len(docs) != 1 or not isinstance(docs[0], dict):
        errors.append("compose.yaml: must be one mapping")
        return
    c = docs[0]
    services = c.get("services") or {}
    declared = set((c.get("volumes") or {}).keys())
    roles = set()
    for name, s in services.items():
        w = f"compose.yaml service {name}"
        if not isinstance(s, dict):
            errors.append(f"{w}: must be a mapping")
            continue
        if (s.get("image") or "").split(":")[0] != IMAGE:
            errors.append(f"{w}: image {s.get('image')} is not activesense (deploy/Dockerfile)")
        # A service that exits (a crash, a host reboot) must come back, as on Kubernetes; a
        # service stopped by the operator must stay stopped.
        if s.get("restart") not in ("unless-stopped", "always", "on-failure"):
            errors.append(f"{w}: restart must be unless-stopped (or always, on-failure), "
                          f"not {s.get('restart')!r}")
        cmd = s.get("command")
        if not isinstance(cmd, list):
            errors.append(f"{w}: command must be a list (the image serves every service)")
            continue
        env = s.get("environment") or {}
        if isinstance(env, list):
            env = dict(e.split("=", 1) if "=" in e else (e, "") for e in env)
        pairs = check_command(w, [str(x) for x in cmd], set(env), ctx, errors)
        roles.add(cmd[0])
        cyclone_vars = set()
        for flag, value in pairs:
            if flag in READ_FILE_FLAGS and value is not None and value not in image_files:
                errors.append(f"{w}: --{flag} {value} is not a file the image holds")
            if flag == "dds-config" and value is not None:
                f = os.path.join(deploy, "cyclonedds", os.path.basename(value))
                if os.path.isfile(f):
                    cyclone_vars |= set(CYCLONE_VAR_RE.findall(open(f).read()))
        for n in env:
            if n not in cyclone_vars and f'"{n}"' not in ctx.code_text():
                errors.append(f"{w}: environment {n} is read by nothing")
        vols = []
        for v in s.get("volumes") or []:
            src_ = v.split(":")[0] if isinstance(v, str) else (v or {}).get("source")
            target = v.split(":")[1] if isinstance(v, str) and ":" in v else (
                (v or {}).get("target") if isinstance(v, dict) else None)
            vols.append(target)
            if src_ and not src_.startswith(("/", ".")) and src_ not in declared:
                errors.append(f"{w}: volume {src_} is not declared under volumes")
        for flag, value in pairs:
            if flag in WRITE_PATH_FLAGS and value is not None:
                if not any(t and (value == t or value.startswith(t.rstrip("/") + "/"))
                           for t in vols):
                    errors.append(f"{w}: --{flag} {value} is on no volume (lost with the "
                                  "container)")
        if cmd[0] == "activesense-api":
            listen = dict(pairs).get("listen", "127.0.0.1:8080")
            lport = listen.rsplit(":", 1)[1]
            if listen.rsplit(":", 1)[0] in ("127.0.0.1", "localhost"):
                errors.append(f"{w}: the API listens on loopback only; the published port "
                              "cannot reach it")
            for p in s.get("ports") or []:
                if str(p).rsplit(":", 1)[-1] != lport:
                    errors.append(f"{w}: port {p} does not lead to where the API listens "
                                  f"({lport})")
        hc = (s.get("healthcheck") or {}).get("test")
        if hc:
            if not isinstance(hc, list) or hc[0] not in ("CMD", "CMD-SHELL"):
                errors.append(f"{w}: healthcheck test must be a CMD list")
            elif hc[0] == "CMD":
                check_command(f"{w} healthcheck", [str(x) for x in hc[1:]], set(), ctx, errors)
    for role in ("activesense-api", "activesense-learner", "activesense-worker"):
        if role not in roles:
            errors.append(f"compose.yaml: no service runs {role}")


def check_deploy(deploy, ctx):
    errors = []
    ctx.cyclone_file = os.path.join(deploy, "cyclonedds", "unicast.xml")
    image_files, image_user = check_dockerfile(deploy, ctx, errors)
    check_compose(deploy, ctx, image_files, errors)
    k8s = os.path.join(deploy, "kubernetes")
    sets = []
    for d, _, files in sorted(os.walk(k8s)):
        if "kustomization.yaml" in files:
            label = rel(d, deploy)
            docs = kustomize(d, deploy, errors)
            sets.append((label, check_manifests(docs, label, ctx, image_files, image_user,
                                                errors)))
    # Every YAML file parses, also one no kustomization names.
    for d, _, files in os.walk(deploy):
        for f in files:
            if f.endswith((".yaml", ".yml")):
                load_yaml_file(os.path.join(d, f), errors)
    if not sets:
        errors.append("kubernetes/: no kustomization found")
    check_cyclone_config(deploy, sets, errors)
    check_worker_identity_script(deploy, ctx, errors)
    # Parse errors are reported once per file, however often a file is read.
    return list(dict.fromkeys(errors))


# ----------------------------------------------------------------------------------------------
# Self-test: each fault must be named


def edit(path, old, new, count=1):
    def apply(root):
        p = os.path.join(root, path)
        text = open(p, encoding="utf-8").read()
        if old not in text:
            raise AssertionError(f"self-test: {path} no longer contains {old!r}")
        open(p, "w", encoding="utf-8").write(text.replace(old, new, count))
    return apply


FAULTS = [
    ("YAML that does not parse", edit("kubernetes/base/worker.yaml", "  replicas: 4\n",
                                      "  replicas: [4\n"), "does not parse as YAML"),
    ("a key twice in one mapping", edit("kubernetes/base/worker.yaml", "  replicas: 4\n",
                                        "  replicas: 4\n  replicas: 4\n"), "twice"),
    ("a selector the template's labels do not match",
     edit("kubernetes/base/worker.yaml", "      app.kubernetes.io/component: worker\n  template:",
          "      app.kubernetes.io/component: workers\n  template:"),
     "does not match the template's labels"),
    ("a flag the binary does not have",
     edit("kubernetes/base/learner.yaml", "            - --solver-threads\n",
          "            - --solver-thread\n"), "has no flag --solver-thread"),
    ("a flag value the binary refuses",
     edit("kubernetes/base/learner.yaml", '            - --solver-threads\n            - "2"',
          '            - --solver-threads\n            - "many"'),
     "started with these flags exited at once (2): activesense-learner: --solver-threads"),
    ("a flag the binary's parser refuses",
     edit("compose.yaml", "      - learner0\n", "      - learner0\n      - --exit-when-done\n"
          "      - now\n"), "refuses these flags: activesense-learner: unexpected argument"),
    ("a Cyclone configuration Cyclone refuses",
     edit("cyclonedds/unicast.xml", "<ParticipantIndex>auto", "<ParticipantIndex>automatic"),
     "started with these flags exited at once"),
    ("a command that is no built binary",
     edit("kubernetes/base/worker.yaml", "command: [activesense-worker]",
          "command: [activesense-wrker]"), "is not one of the built binaries"),
    ("a service mounting another role's Secret",
     edit("kubernetes/base/api.yaml", "secretName: activesense-dds-api",
          "secretName: activesense-dds-learner"),
     "mounts Secret activesense-dds-learner, not its role's activesense-dds-api"),
    ("a worker's identity from another role's Secret",
     edit("kubernetes/base/worker.yaml", "secretName: activesense-dds-workers",
          "secretName: activesense-dds-learner"),
     "mounts Secret activesense-dds-learner, not the workers' activesense-dds-workers"),
    ("a worker container holding every worker's key",
     edit("kubernetes/base/worker.yaml", "            - name: dds-security\n"
          "              mountPath: /etc/activesense/dds-security\n              readOnly: true\n",
          "            - name: dds-security\n"
          "              mountPath: /etc/activesense/dds-security\n              readOnly: true\n"
          "            - name: dds-workers\n"
          "              mountPath: /etc/activesense/dds-workers\n              readOnly: true\n"),
     "mounts the Secret activesense-dds-workers itself"),
    ("a worker's identity on disk",
     edit("kubernetes/base/worker.yaml", "            medium: Memory\n", ""),
     "must be in memory"),
    ("an init container that picks no identity",
     edit("kubernetes/base/worker.yaml", 'cp "$from/$POD_NAME.$f" "$to/$f"',
          'cp "$from/activesense-worker-0.$f" "$to/$f"'),
     "did not give activesense-worker-1 its identity"),
    ("a world-readable Secret",
     edit("kubernetes/base/learner.yaml", "defaultMode: 0440", "defaultMode: 0444"),
     "is world-readable"),
    ("a service without the secure mode",
     edit("kubernetes/base/api.yaml", "            - --dds-security-dir\n"
          "            - /etc/activesense/dds-security\n", ""),
     "runs without --dds-security-dir"),
    ("a volumeMount of no volume",
     edit("kubernetes/base/worker.yaml", "            - name: cyclonedds\n              mountPath",
          "            - name: cyclone\n              mountPath"), "names no volume of the pod"),
    ("a Service port the pods do not expose",
     edit("kubernetes/base/api.yaml", "      targetPort: http\n", "      targetPort: web\n"),
     "which Deployment/activesense-api does not expose"),
    ("a probe on a path the API does not serve",
     edit("kubernetes/base/api.yaml", "              path: /healthz\n",
          "              path: /health\n"),
     "path /health answers 404"),
    ("a probe on a port the API does not listen on",
     edit("kubernetes/base/api.yaml", "            - 0.0.0.0:8080", "            - 0.0.0.0:8081"),
     "is not where the API listens (8081)"),
    ("an environment variable nothing reads",
     edit("kubernetes/base/worker.yaml", "            # its certificate names.\n"
          "            - name: POD_NAME\n",
          "            - name: ACTIVESENSE_WORKERS\n              value: \"3\"\n"
          "            - name: POD_NAME\n"), "env ACTIVESENSE_WORKERS is read by nothing"),
    ("a $(VAR) the container does not set",
     edit("kubernetes/base/learner.yaml", "            - $(POD_NAME)", "            - $(POD)"),
     "names $(POD), which the container does not set"),
    ("a ConfigMap one byte off the Cyclone file",
     edit("kubernetes/base/cyclonedds-configmap.yaml", "<AllowMulticast>false",
          "<AllowMulticast>False"), "unicast.xml differs from cyclonedds/unicast.xml"),
    ("a configuration file no mount provides",
     edit("kubernetes/base/worker.yaml", "/etc/activesense/cyclonedds/unicast.xml",
          "/etc/activesense/cyclone/unicast.xml"), "is neither in a mounted ConfigMap"),
    ("a store on a volume that does not persist",
     edit("kubernetes/base/learner.yaml", "            - /var/lib/activesense-learner\n",
          "            - /tmp/learner\n"), "which does not persist"),
    ("a Dockerfile COPY of a missing source",
     edit("Dockerfile", "COPY proto proto", "COPY protos proto"),
     "COPY source protos is not in the repository"),
    ("a Dockerfile building another image than the manifests run",
     edit("Dockerfile", "-t activesense:latest", "-t sensing:latest"),
     "builds sensing:latest, but the manifests run activesense"),
    ("an image that runs as root", edit("Dockerfile", "USER 10001:10001", "USER root"),
     "must be a numeric non-root uid"),
    ("a pod running as root",
     edit("kubernetes/base/worker.yaml", "        runAsUser: 10001", "        runAsUser: 0"),
     "must run as a non-root user"),
    ("an autoscaler of a missing Deployment",
     edit("kubernetes/overlays/large/worker-autoscaler.yaml", "    name: activesense-worker\n",
          "    name: activesense-workers\n"), "scales StatefulSet/activesense-workers"),
    ("a worker without CPU limits",
     edit("kubernetes/base/worker.yaml", "            limits:\n              cpu: \"1\"\n",
          "            limits:\n"), "a worker needs CPU limits"),
    ("a kustomization resource that does not exist",
     edit("kubernetes/base/kustomization.yaml", "  - worker.yaml", "  - workers.yaml"),
     "resource workers.yaml does not exist"),
    ("replicas of a workload that does not exist",
     edit("kubernetes/overlays/small/kustomization.yaml", "  - name: activesense-worker\n",
          "  - name: activesense-workr\n"), "replicas names activesense-workr"),
    ("a StatefulSet whose Service is not headless",
     edit("kubernetes/base/learner.yaml", "  clusterIP: None\n", ""), "must be headless"),
    ("a PVC claim that is not there",
     edit("kubernetes/base/api.yaml", "claimName: activesense-api-db", "claimName: api-db"),
     "claims api-db, which is no PersistentVolumeClaim"),
    ("an API on loopback only",
     edit("compose.yaml", "      - 0.0.0.0:8080", "      - 127.0.0.1:8080"),
     "listens on loopback only"),
    ("a compose volume not declared",
     edit("compose.yaml", "      - api-db:/var/lib/activesense",
          "      - apidb:/var/lib/activesense"),
     "volume apidb is not declared"),
    ("a compose command with an unknown flag",
     edit("compose.yaml", "      - --state-dir\n", "      - --state\n"), "has no flag --state"),
    ("a compose service that is not restarted",
     edit("compose.yaml", "    restart: unless-stopped\n", ""), "restart must be unless-stopped"),
    ("a compose environment variable nothing reads",
     edit("compose.yaml", "  ACTIVESENSE_DDS_PEER_API: api\n",
          "  ACTIVESENSE_DDS_PEER_APIS: api\n"), "environment ACTIVESENSE_DDS_PEER_APIS is read"),
]


def self_test(deploy, ctx):
    clean = check_deploy(deploy, ctx)
    if clean:
        print("self-test: the files as they are must pass first:\n  " + "\n  ".join(clean))
        return 1
    failures = check_cleanup_helpers()
    for what, apply, expected in FAULTS:
        with tempfile.TemporaryDirectory(prefix="check-deploy-") as tmp:
            copy_ = os.path.join(tmp, "deploy")
            shutil.copytree(deploy, copy_)
            apply(copy_)
            errors = check_deploy(copy_, ctx)
            if any(expected in e for e in errors):
                print(f"ok: {what}: named ({len(errors)} complaint(s))")
            else:
                failures += 1
                print(f"FAIL: {what}: expected a complaint containing {expected!r}, got:\n  " +
                      ("\n  ".join(errors) or "(none)"))
    print(f"self-test: {len(FAULTS) - failures} of {len(FAULTS)} faults named")
    return 1 if failures else 0


# ----------------------------------------------------------------------------------------------
# The runtime stage's contents


def check_installed_api(root, out, build_dir, cmake, ctx, chroot):
    """The Dockerfile's install step and layout: `cmake --install --component api` into a prefix,
    its share/ where the runtime stage puts it, Debian's chart library where the API looks, a
    database directory of the image's user; the API from the chroot, as uid 10001, must serve
    /healthz, the dashboard and the chart library (200 each), and exit 0 on SIGTERM."""
    prefix = os.path.join(out, "install")
    r = subprocess.run([cmake, "--install", build_dir, "--prefix", prefix, "--component", "api"],
                       capture_output=True, text=True)
    if r.returncode != 0:
        print(f"FAIL: cmake --install --component api: {r.stderr.strip()}")
        return 1
    shutil.copytree(os.path.join(prefix, "share"), os.path.join(root, "opt/activesense/share"))
    chart = "/usr/share/javascript/chart.js/chart.min.js"
    os.makedirs(os.path.dirname(root + chart), exist_ok=True)
    shutil.copy(os.path.realpath(chart), root + chart)
    for d in ("var/lib/activesense", "tmp"):
        os.makedirs(os.path.join(root, d), exist_ok=True)
        os.chown(os.path.join(root, d), 10001, 10001)
    log = os.path.join(out, "api.log")
    # A container has /proc, where the API finds its own path and so the dashboard next to it:
    # mounted in a mount namespace of the API's own, gone with it. exec keeps the API's pid.
    os.makedirs(os.path.join(root, "proc"), exist_ok=True)
    api = [chroot, "--userspec=10001:10001", root, "/opt/activesense/bin/activesense-api",
           "--listen", "127.0.0.1:0", "--port-file", "/tmp/api.port", "--db",
           "/var/lib/activesense/results.sqlite", "--domain", str(ctx.domain)]
    with open(log, "w") as f:
        proc = subprocess.Popen(
            [shutil.which("unshare") or "/usr/bin/unshare", "--mount", "sh", "-c",
             'mount -t proc proc "$0/proc" && exec "$@"', root] + api,
            stdout=f, stderr=subprocess.STDOUT, env={"PATH": "/usr/sbin:/usr/bin:/sbin:/bin"})
    failures = 0
    try:
        why = ctx.wait_ready(proc, "listening on http://", log)
        if why:
            print(f"FAIL: activesense-api in the chroot as uid 10001: {why}")
            return 1
        port = open(os.path.join(root, "tmp/api.port")).read().strip()
        for path in ("/healthz", "/", "/dashboard/chart.js"):
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{port}{path}", timeout=10) as r:
                    status = r.status
            except urllib.error.HTTPError as e:
                status = e.code
            failures += status != 200
            print(f"{'ok' if status == 200 else 'FAIL'}: the installed API in the chroot as uid "
                  f"10001 answers GET {path} {status}")
    finally:
        why = ctx.stop(proc, log)
        if why:
            failures += 1
            print(f"FAIL: activesense-api in the chroot: {why}")
    return failures


def check_runtime(repo, ctx, out, build_dir=None, cmake="cmake"):
    """collect-runtime gathers the binaries and their libraries; each then runs --help from that
    directory alone: in a chroot holding only it and the C library (as root), else with
    LD_LIBRARY_PATH pointing at it and `ldd` showing every library resolved there or in glibc."""
    shutil.rmtree(out, ignore_errors=True)
    script = os.path.join(repo, "deploy", "container", "collect-runtime")
    bins = [ctx.binaries[b] for b in BINARIES]
    r = subprocess.run(["bash", script, out] + bins, capture_output=True, text=True)
    if r.returncode != 0:
        print(f"collect-runtime failed ({r.returncode}): {r.stderr}")
        return 1
    libs = sorted(os.listdir(os.path.join(out, "lib")))
    print(f"collect-runtime: {len(bins)} binaries, {len(libs)} libraries: {' '.join(libs)}")
    failures = 0
    if os.geteuid() == 0 and shutil.which("chroot"):
        root = os.path.join(out, "root")
        os.makedirs(os.path.join(root, "opt"), exist_ok=True)
        shutil.copytree(out + "/bin", os.path.join(root, "opt/activesense/bin"))
        shutil.copytree(out + "/lib", os.path.join(root, "opt/activesense/lib"))
        # The C library and its loader, as the runtime image has them.
        glibc = subprocess.run(["ldd"] + bins, capture_output=True, text=True).stdout
        for path in set(re.findall(r"(/\S*/(?:libc|libm|ld-linux[^/\s]*)\.so[.\d]*)", glibc)):
            dest = os.path.join(root, path.lstrip("/"))
            os.makedirs(os.path.dirname(dest), exist_ok=True)
            shutil.copy2(os.path.realpath(path), dest)
        # The libraries found as the Dockerfile makes them found: ld.so.conf.d and ldconfig.
        os.makedirs(os.path.join(root, "etc/ld.so.conf.d"), exist_ok=True)
        with open(os.path.join(root, "etc/ld.so.conf"), "w") as f:
            f.write("include /etc/ld.so.conf.d/*.conf\n")
        with open(os.path.join(root, "etc/ld.so.conf.d/activesense.conf"), "w") as f:
            f.write("/opt/activesense/lib\n")
        subprocess.run([shutil.which("ldconfig") or "/sbin/ldconfig", "-r", root], check=True)
        chroot = shutil.which("chroot") or "/usr/sbin/chroot"
        for b in BINARIES:
            r = subprocess.run([chroot, root, "/opt/activesense/bin/" + b, "--help"],
                               capture_output=True, text=True, env={"PATH": "/opt/activesense/bin"})
            ok = r.returncode == 0 and "usage" in r.stdout.lower()
            failures += not ok
            print(f"{'ok' if ok else 'FAIL'}: {b} --help in a chroot of the collected files: "
                  f"exit {r.returncode} {r.stderr.strip()[:300]}")
        # A worker on DDS with deploy/'s Cyclone file and in the secure mode (the security plugins
        # are loaded at run time, so collect-runtime must have found them), from the chroot: up,
        # then SIGTERM, exit 0.
        os.makedirs(os.path.join(root, "etc/activesense/cyclonedds"), exist_ok=True)
        shutil.copy(os.path.join(repo, "deploy/cyclonedds/unicast.xml"),
                    os.path.join(root, "etc/activesense/cyclonedds/unicast.xml"))
        shutil.copytree(os.path.join(ctx.certs(), "workers", "x0"),
                        os.path.join(root, SECURITY_MOUNT.lstrip("/")))
        log = os.path.join(out, "worker.log")
        with open(log, "w") as f:
            proc = subprocess.Popen(
                [chroot, root, "/opt/activesense/bin/activesense-worker", "--id", "x0",
                 "--domain", str(ctx.domain), "--dds-config",
                 "/etc/activesense/cyclonedds/unicast.xml", "--dds-security-dir", SECURITY_MOUNT],
                stdout=f, stderr=subprocess.STDOUT,
                env={"ACTIVESENSE_DDS_INTERFACE": "lo", "ACTIVESENSE_DDS_PEER_API": "127.0.0.1"})
        deadline = time.monotonic() + 20
        while proc.poll() is None and "started on DDS domain" not in open(log).read() and \
                time.monotonic() < deadline:
            time.sleep(0.05)
        code = stop_process(proc)
        ok = code == 0 and "started on DDS domain" in open(log).read()
        failures += not ok
        print(f"{'ok' if ok else 'FAIL'}: activesense-worker on secure DDS in the chroot: " +
              (f"exit {code}" if code is not None else "killed after 30 s of SIGTERM") + "; " +
              last_line(log))
        if build_dir:
            failures += check_installed_api(root, out, build_dir, cmake, ctx, chroot)
    else:
        print("not root: no chroot; checking with ldd instead")
        env = dict(os.environ, LD_LIBRARY_PATH=os.path.join(out, "lib"))
        for b in BINARIES:
            r = subprocess.run(["ldd", os.path.join(out, "bin", b)], capture_output=True,
                               text=True, env=env)
            bad = [line for line in r.stdout.splitlines() if "=>" in line and
                   os.path.join(out, "lib") not in line and
                   not re.search(r"/(libc|libm|libpthread|libdl|librt|ld-linux)", line) and
                   "linux-vdso" not in line]
            failures += bool(bad)
            print(f"{'ok' if not bad else 'FAIL'}: {b}: " +
                  ("every library from the collected ones or glibc" if not bad else
                   "; ".join(bad)))
    return 1 if failures else 0


# A small experiment (three batches of four episodes, a short evaluation): every phase runs.
SMALL_EXPERIMENT = {
    "training": {"max_batches": 3, "episodes_per_batch": 4},
    "evaluation": {"tuning_episodes": 2, "evaluation_episodes": 4, "baselines": ["pointing"],
                   "tuning_values": [1.0], "also": ["ball"]},
}


def http_json(method, url, body=None, token=None):
    data = json.dumps(body).encode() if body is not None else None
    headers = {"Content-Type": "application/json"} if data else {}
    if token:
        headers["Authorization"] = "Bearer " + token
    req = urllib.request.Request(url, data=data, method=method, headers=headers)
    with urllib.request.urlopen(req, timeout=10) as r:
        return r.status, json.loads(r.read() or b"null")


def live_counts(api):
    with urllib.request.urlopen(api + "/metrics", timeout=10) as r:
        metrics = r.read().decode()
    return {m.group(1): float(m.group(2)) for m in re.finditer(
        r'^activesense_processes_live\{role="(\w+)"\} (\S+)$', metrics, re.M)}, metrics


def run_cluster(deploy, ctx, workers=2, discover_s=20, experiment=True):
    """The base manifests' API, learner and worker command lines (launch: on loopback, with the
    Cyclone file of deploy/) find one another within discover_s (the API counts them live) and
    run an experiment submitted over HTTP to the end: SUCCEEDED, every training episode stored,
    every process exiting 0 on SIGTERM. Returns the failures."""
    errors = []
    docs = kustomize(os.path.join(deploy, "kubernetes", "base"), deploy, errors)
    by_binary = {}
    for _, d in docs:
        for c in containers(d):
            argv = list(c.get("command") or []) + [str(a) for a in c.get("args") or []]
            if argv:
                by_binary[argv[0]] = argv
    for b in ("activesense-api", "activesense-learner", "activesense-worker"):
        if b not in by_binary:
            errors.append(f"no container runs {b}")
    if errors:
        return errors
    cyclone_file = os.path.join(deploy, "cyclonedds", "unicast.xml")
    tmp = tempfile.mkdtemp(prefix="check-deploy-cluster-")
    procs = []
    failures = []
    try:
        plan = [("api", by_binary["activesense-api"], {}),
                ("learner", by_binary["activesense-learner"],
                 {"POD_NAME": "activesense-learner-0"})]
        plan += [(f"worker{i}", by_binary["activesense-worker"],
                  {"POD_NAME": f"activesense-worker-{i}"}) for i in range(workers)]
        for name, argv, values in plan:
            root = os.path.join(tmp, name)
            os.makedirs(root)
            log = os.path.join(root, "log")
            proc, ready = ctx.launch(argv, cyclone_file, root, log, values)
            procs.append((name, proc, log))
            why = ctx.wait_ready(proc, ready, log)
            if why:
                failures.append(f"{name} ({' '.join(argv)}): {why}")
                return failures
        api = "http://127.0.0.1:" + open(os.path.join(tmp, "api", "api.port")).read().strip()
        start = time.monotonic()
        want = {"learner": 1.0, "worker": float(workers)}
        gauge = {}
        while time.monotonic() - start < discover_s:
            gauge, _ = live_counts(api)
            if gauge == want:
                break
            time.sleep(0.2)
        print(f"discovery: the API counts {gauge} live after {time.monotonic() - start:.1f} s")
        if gauge != want:
            failures.append(f"discovery: the API saw {gauge} live within {discover_s} s, not "
                            f"1 learner and {workers} workers")
            return failures
        if not experiment:
            return failures
        # A write token made on the API's database as an operator would (deploy/README.md).
        db = os.path.join(tmp, "api", dict(flag_values(by_binary["activesense-api"]))["db"]
                          .lstrip("/"))
        made = subprocess.run([ctx.binaries["activesense-api"], "token", "create", "--db", db,
                               "--scope", "write"], capture_output=True, text=True, timeout=30)
        if made.returncode != 0:
            failures.append(f"token create on {db}: {made.stderr.strip()}")
            return failures
        token = made.stdout.strip()
        start = time.monotonic()
        status, created = http_json("POST", api + "/api/v1/experiments",
                                    {"name": "deploy-check", "config": SMALL_EXPERIMENT}, token)
        if status != 201:
            failures.append(f"POST /api/v1/experiments answered {status}: {created}")
            return failures
        state = None
        while time.monotonic() - start < 180:
            _, e = http_json("GET", api + "/api/v1/experiments/" + created["id"], token=token)
            state = e.get("state")
            if state in ("SUCCEEDED", "FAILED", "STOPPED"):
                break
            time.sleep(0.2)
        took = time.monotonic() - start
        gauge, metrics = live_counts(api)
        ingested = re.search(r"^activesense_episodes_ingested_total (\S+)$", metrics, re.M)
        expected = SMALL_EXPERIMENT["training"]["max_batches"] * \
            SMALL_EXPERIMENT["training"]["episodes_per_batch"]
        print(f"experiment {created['id']}: {state} after {took:.1f} s with {workers} workers; "
              f"live {gauge}; episodes ingested {ingested and ingested.group(1)}")
        if state != "SUCCEEDED":
            failures.append(f"the experiment ended {state}: {e.get('error')}")
        if gauge.get("learner") != 1 or gauge.get("worker") != workers:
            failures.append(f"the API saw {gauge} live, not 1 learner and {workers} workers")
        if not ingested or float(ingested.group(1)) < expected:
            failures.append(f"fewer than the {expected} training episodes ingested")
    finally:
        for name, proc, log in reversed(procs):
            why = ctx.stop(proc, log)
            if why:
                failures.append(f"{name}: {why}")
        if failures:
            for name, _, log in procs:
                failures.append(f"{name} log (last lines):\n" +
                                "".join(open(log).readlines()[-5:]))
        shutil.rmtree(tmp, ignore_errors=True)
    return failures


def cluster_test(deploy, ctx):
    """run_cluster on deploy/ as it is; then on a copy whose Cyclone file lists only a peer that
    does not resolve, where the processes must not find one another (so it is the file's peers
    that did)."""
    failures = run_cluster(deploy, ctx)
    for f in failures:
        print("FAIL: " + f)
    with tempfile.TemporaryDirectory(prefix="check-deploy-nopeers-") as tmp:
        copy_ = os.path.join(tmp, "deploy")
        shutil.copytree(deploy, copy_)
        path = os.path.join(copy_, "cyclonedds", "unicast.xml")
        text = open(path).read()
        # No peers at all would not do: Cyclone then falls back to its own address, which on
        # loopback reaches everyone.
        stripped = re.sub(r"<Peers>.*?</Peers>", '<Peers><Peer address="peer.invalid"/></Peers>',
                          text, flags=re.S)
        if stripped == text:
            print("FAIL: the Cyclone file has no <Peers> to take away")
            return 1
        open(path, "w").write(stripped)
        without = run_cluster(copy_, ctx, discover_s=5, experiment=False)
        if any(f.startswith("discovery:") for f in without):
            print("ok: with a peer that names none of them the processes did not find one another")
        else:
            failures.append("with a peer that names none of them they still found one another")
            print("FAIL: with a peer that names none of them they still found one another: " +
                  "; ".join(without))
    return 1 if failures else 0


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repo", required=True)
    ap.add_argument("--deploy")
    for b in ("api", "learner", "worker", "cli"):
        ap.add_argument("--" + b, required=True)
    ap.add_argument("--domain", type=int, required=True)
    ap.add_argument("--self-test", action="store_true")
    ap.add_argument("--runtime-dir")
    ap.add_argument("--cluster", action="store_true")
    ap.add_argument("--build-dir", help="with --runtime-dir: the build to install from")
    ap.add_argument("--cmake", default="cmake")
    a = ap.parse_args()
    ctx = Context(os.path.abspath(a.repo), {
        "activesense-api": os.path.abspath(a.api),
        "activesense-learner": os.path.abspath(a.learner),
        "activesense-worker": os.path.abspath(a.worker),
        "activesense": os.path.abspath(a.cli)}, a.domain)
    deploy = os.path.abspath(a.deploy or os.path.join(a.repo, "deploy"))
    try:
        if a.runtime_dir:
            return check_runtime(ctx.repo, ctx, a.runtime_dir, a.build_dir, a.cmake)
        if a.cluster:
            return cluster_test(deploy, ctx)
        if a.self_test:
            return self_test(deploy, ctx)
        errors = check_deploy(deploy, ctx)
        for e in errors:
            print("deploy/" + e)
        print(f"check_deploy: {len(errors)} problem(s) in {deploy}")
        return 1 if errors else 0
    finally:
        ctx.close()


if __name__ == "__main__":
    sys.exit(main())
