#!/usr/bin/env python3
"""The dashboard in Debian's headless Chromium, driven by python3-selenium and chromium-driver.

Starts activesense-api, a learner and a worker on loopback (DDS domain 200 unless --domain), runs
one small experiment to the end and loads the dashboard on it: no console errors, no request that
leaves loopback (the performance log), one chart point per stored batch, the comparison and paired
tables equal GET .../evaluations, nothing wider than a phone's viewport. Then a second experiment
is watched while it runs: its worker is paused (SIGSTOP) so that the page is checked against a
known number of batches, resumed, and the chart must grow to every batch and the page stop
polling once the experiment has ended. Screenshots at 1280x800 and 390x844 go to --out.

A missing browser, driver or selenium is a failure (scripts/setup installs them), not a skip.
"""
import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import time
import urllib.request

CONFIG_FINISHED = {
    "training": {"max_batches": 3, "episodes_per_batch": 4},
    "evaluation": {"tuning_episodes": 2, "evaluation_episodes": 4, "baselines": ["pointing"],
                   "tuning_values": [1.0], "also": ["ball"]},
}
CONFIG_RUNNING = {
    "training": {"max_batches": 6, "episodes_per_batch": 4},
    "evaluation": {"tuning_episodes": 2, "evaluation_episodes": 3, "baselines": ["pointing"],
                   "tuning_values": [1.0], "also": []},
}
VIEWPORTS = {"desktop": (1280, 800), "phone": (390, 844)}

failures = []


def check(ok, what):
    print(("ok   " if ok else "FAIL ") + what, flush=True)
    if not ok:
        failures.append(what)
    return ok


def fatal(message):
    print("dashboard_test: " + message, file=sys.stderr, flush=True)
    sys.exit(1)


def eventually(f, seconds=120, step=0.2):
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        value = f()
        if value:
            return value
        time.sleep(step)
    return f()


class Cluster:
    def __init__(self, args):
        self.args = args
        self.dir = args.out
        self.procs = {}
        self.port = None

    def start(self, name, argv):
        log = open(os.path.join(self.dir, name + ".log"), "w")
        self.procs[name] = subprocess.Popen(argv, stdout=log, stderr=subprocess.STDOUT,
                                            stdin=subprocess.DEVNULL)

    def start_api(self):
        port_file = os.path.join(self.dir, "api.port")
        db = os.path.join(self.dir, "results.sqlite")
        for path in (port_file, db, db + "-wal", db + "-shm"):
            if os.path.exists(path):
                os.remove(path)
        self.start("api", [self.args.api, "--listen", "127.0.0.1:0", "--port-file", port_file,
                           "--db", db, "--domain", str(self.args.domain)])

        def port():
            try:
                text = open(port_file).read()
                return int(text) if text.endswith("\n") else None
            except (OSError, ValueError):
                return None
        self.port = eventually(port, 20, 0.05)
        if not self.port:
            fatal("activesense-api did not start; see " + os.path.join(self.dir, "api.log"))
        # The test's own requests carry a write token; the page gets a read token in its URL.
        self.write_token = self.make_token(db, "write")
        self.read_token = self.make_token(db, "read")

    def make_token(self, db, scope):
        out = subprocess.run([self.args.api, "token", "create", "--db", db, "--scope", scope],
                             capture_output=True, text=True, timeout=30)
        if out.returncode != 0 or not out.stdout.startswith("as_"):
            fatal("token create failed: " + out.stderr)
        return out.stdout.strip()

    def headers(self):
        return {"Authorization": "Bearer " + self.write_token}

    def start_services(self):
        state = os.path.join(self.dir, "learner-state")
        shutil.rmtree(state, ignore_errors=True)
        self.start("learner", [self.args.learner, "--domain", str(self.args.domain), "--id",
                               "learner0", "--state-dir", state, "--solver-threads", "1",
                               "--worker-timeout-s", "30"])
        self.start("worker", [self.args.worker, "--domain", str(self.args.domain), "--id", "w0"])

    def url(self, path=""):
        return "http://127.0.0.1:%d%s" % (self.port, path)

    def get(self, path):
        req = urllib.request.Request(self.url(path), headers=self.headers())
        with urllib.request.urlopen(req, timeout=20) as r:
            return json.load(r)

    def submit(self, name, config):
        req = urllib.request.Request(self.url("/api/v1/experiments"),
                                     json.dumps({"name": name, "config": config}).encode(),
                                     {"Content-Type": "application/json", **self.headers()})
        with urllib.request.urlopen(req, timeout=20) as r:
            return json.load(r)["id"]

    def experiment(self, id):
        return self.get("/api/v1/experiments/" + id)

    def batches(self, id):
        return self.get("/api/v1/experiments/%s/batches?max_results=1000" % id)["batches"]

    def stop(self):
        for p in self.procs.values():
            if p.poll() is None:
                p.send_signal(signal.SIGCONT)
                p.terminate()
        for p in self.procs.values():
            try:
                p.wait(10)
            except subprocess.TimeoutExpired:
                p.kill()


def make_driver(args):
    try:
        from selenium import webdriver
        from selenium.webdriver.chrome.service import Service
    except ImportError:
        fatal("python3-selenium is missing: run scripts/setup (apt-get install python3-selenium)")
    for path in (args.chromium, args.chromedriver):
        if not os.access(path, os.X_OK):
            fatal(path + " is missing: run scripts/setup (apt-get install chromium chromium-driver)")
    options = webdriver.ChromeOptions()
    options.binary_location = args.chromium
    for flag in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
                 "--window-size=1280,800", "--no-first-run", "--disable-extensions",
                 "--disable-background-networking", "--disable-component-update",
                 "--disable-sync", "--disable-default-apps", "--metrics-recording-only",
                 # A request for any other host fails here, and still shows in the log below.
                 "--host-resolver-rules=MAP * ~NOTFOUND, EXCLUDE 127.0.0.1"):
        options.add_argument(flag)
    options.set_capability("goog:loggingPrefs", {"browser": "ALL", "performance": "ALL"})
    return webdriver.Chrome(service=Service(args.chromedriver), options=options)


def console_errors(driver):
    return [e for e in driver.get_log("browser") if e.get("level") == "SEVERE"]


all_urls = []  # every request the browser made, over the whole test
all_requests = []  # (url, headers) of each


def requested_urls(driver):
    """The requests since the last call (the log is read once); all of them in all_urls."""
    urls = []
    for entry in driver.get_log("performance"):
        message = json.loads(entry["message"])["message"]
        if message.get("method") == "Network.requestWillBeSent":
            request = message["params"]["request"]
            urls.append(request["url"])
            all_requests.append((request["url"], request.get("headers", {})))
    all_urls.extend(urls)
    return urls


def chart_points(driver, canvas):
    return driver.execute_script(
        "const c = window.Chart && Chart.getChart(document.getElementById(arguments[0]));"
        "return c ? c.data.datasets.map(d => d.data.length) : null;", canvas)


def cells(driver, table):
    return driver.execute_script(
        "return [...document.querySelectorAll('#' + arguments[0] + ' tbody tr')].map(tr =>"
        " [tr.dataset.policy || tr.dataset.pair || '',"
        "  ...[...tr.children].map(c => c.textContent.trim())]);", table)


def check_page(driver, cluster, id, label):
    errors = console_errors(driver)
    check(not errors, label + ": no console errors " + (json.dumps(errors) if errors else ""))
    origin = cluster.url("/")
    requested_urls(driver)
    away = [u for u in all_urls if not u.startswith(origin) and not u.startswith("data:")]
    check(all_urls and not away, "%s: %d requests so far, all to %s %s" %
          (label, len(all_urls), origin, away if away else ""))
    width = driver.execute_script(
        "return [document.documentElement.scrollWidth, window.innerWidth]")
    check(width[0] <= width[1], "%s: nothing wider than the viewport (%s)" % (label, width))
    unlabeled = driver.execute_script(
        "return [...document.querySelectorAll('input')].filter(i => !i.labels.length).length +"
        " [...document.querySelectorAll('thead th')].filter(t => t.scope !== 'col').length")
    check(unlabeled == 0, label + ": every input has a label, every column header a scope")


def check_evaluation_tables(driver, evaluation, label):
    rows = {r[0]: r[1:] for r in cells(driver, "comparison")}
    check(len(rows) == len(evaluation["evaluation"]),
          "%s: %d comparison rows for %d evaluated strategies" %
          (label, len(rows), len(evaluation["evaluation"])))
    for e in evaluation["evaluation"]:
        s, row = e["summary"], rows.get(e["policy"])
        want = [str(s["episodes"]),
                "%.1f ± %.1f %%" % (100 * s["success_ratio"], 100 * s["success_ci95"]),
                "%.3f ± %.3f" % (s["return_mean"], s["return_ci95"]),
                "%.1f %%" % (100 * s["lost_ball_fraction"]), str(s["goals"])]
        check(row is not None and row[1:] == want,
              "%s: row %s is %s (evaluations say %s)" % (label, e["policy"], row, want))
    pairs = {r[0]: r[1:] for r in cells(driver, "paired")}
    check(len(pairs) == len(evaluation["paired"]), "%s: %d paired rows" % (label, len(pairs)))
    for p in evaluation["paired"]:
        row = pairs.get(p["a"] + "/" + p["b"])
        d = p["return_difference"]
        want = [str(p["episodes"]), "%.3f" % d["mean"],
                "[%.3f, %.3f]" % tuple(d["ci95"]), str(p["goals"]["a_only"]),
                str(p["goals"]["b_only"])]
        check(row is not None and row[1:6] == want,
              "%s: pair %s/%s is %s (evaluations say %s)" % (label, p["a"], p["b"], row, want))


def check_curves(driver, cluster, id, label, evaluation):
    n = len(cluster.batches(id))
    baselines = len([e for e in evaluation["evaluation"] if e["policy"] != "learned"]) \
        if evaluation else 0
    for canvas in ("chart-return", "chart-success", "chart-lost"):
        points = chart_points(driver, canvas)
        check(points is not None and points[0] == n and len(points) == 1 + baselines,
              "%s: %s has %s points per line for %d batches, %d baseline lines" %
              (label, canvas, points, n, baselines))
    return n


def main():
    parser = argparse.ArgumentParser()
    for flag in ("api", "learner", "worker", "out"):
        parser.add_argument("--" + flag, required=True)
    parser.add_argument("--domain", type=int, default=200)
    parser.add_argument("--chromium", default="/usr/bin/chromium")
    parser.add_argument("--chromedriver", default="/usr/bin/chromedriver")
    args = parser.parse_args()
    os.makedirs(args.out, exist_ok=True)
    driver = make_driver(args)
    cluster = Cluster(args)
    try:
        cluster.start_api()
        cluster.start_services()
        # A finished experiment.
        done = cluster.submit("finished", CONFIG_FINISHED)
        if not eventually(lambda: cluster.experiment(done)["state"] == "SUCCEEDED", 300, 0.5):
            fatal("experiment %s did not succeed: %s" % (done, cluster.experiment(done)))
        evaluation = cluster.get("/api/v1/experiments/%s/evaluations" % done)["evaluations"][0]
        # Without a token the page says what is missing; a link with #token=… gives it one, which
        # leaves the address bar at once and stays in the tab's session storage.
        driver.get(cluster.url("/"))
        said = eventually(lambda: driver.execute_script(
            "const p = document.getElementById('list-error');"
            "return !p.hidden && p.textContent"), 20)
        check(bool(said) and "UNAUTHENTICATED" in said, "no token: %r shown" % said)
        console_errors(driver)  # drained: the 401 is logged as an error
        driver.get("about:blank")
        driver.get(cluster.url("/#token=" + cluster.read_token + "&" + done))
        eventually(lambda: driver.execute_script("return location.hash") == "#" + done, 10)
        check(driver.execute_script("return sessionStorage.getItem('activesense.token')") ==
              cluster.read_token, "the fragment's token is kept in session storage")
        check("token=" not in driver.current_url, "the token left the address bar")
        eventually(lambda: driver.execute_script(
            "return document.body.dataset.polling === 'no' && "
            "document.getElementById('detail').dataset.batches"), 30)
        check_curves(driver, cluster, done, "finished", evaluation)
        check_evaluation_tables(driver, evaluation, "finished")
        check(driver.execute_script("return document.getElementById('policy-link').href")
              .endswith("/api/v1/experiments/%s/policies/latest" % done), "finished: policy link")
        for viewport, (w, h) in VIEWPORTS.items():
            driver.set_window_size(w, h)
            inner = driver.execute_script("return [window.innerWidth, window.innerHeight]")
            if inner != [w, h]:  # the window's frame: make the page itself w x h
                driver.set_window_size(2 * w - inner[0], 2 * h - inner[1])
            time.sleep(0.5)
            check_page(driver, cluster, done, "finished at %dx%d" % (w, h))
            path = os.path.join(args.out, "dashboard-finished-%s.png" % viewport)
            driver.save_screenshot(path)
            check(os.path.getsize(path) > 10000, "screenshot " + path)
        driver.set_window_size(*VIEWPORTS["desktop"])

        # A running one, watched: the worker paused after the first batch.
        running = cluster.submit("running", CONFIG_RUNNING)
        worker = cluster.procs["worker"]
        if not eventually(lambda: len(cluster.batches(running)) >= 1, 300, 0.05):
            fatal("experiment %s stored no batch: %s" % (running, cluster.experiment(running)))
        worker.send_signal(signal.SIGSTOP)
        time.sleep(1)  # a batch whose episodes had all arrived may still be learned and stored
        before = len(cluster.batches(running))
        driver.get(cluster.url("/#" + running))
        eventually(lambda: driver.execute_script(
            "return document.getElementById('detail').dataset.batches === arguments[0]",
            str(before)), 30)
        check(driver.execute_script("return document.body.dataset.polling") == "yes",
              "running: the page polls")
        check_curves(driver, cluster, running, "running (paused at %d batches)" % before, None)
        path = os.path.join(args.out, "dashboard-running-desktop.png")
        driver.save_screenshot(path)
        # A token typed into the page goes with every API request from then on.
        requested_urls(driver)
        field = driver.find_element("id", "token")
        field.clear()
        field.send_keys(cluster.read_token)
        driver.find_element("css selector", "#token-form button[type=submit]").click()
        eventually(lambda: any("/api/v1/" in u for u in requested_urls(driver)), 10)
        check(driver.execute_script("return sessionStorage.getItem('activesense.token')") ==
              cluster.read_token, "running: the token is kept in session storage")
        mark = len(all_requests)
        time.sleep(2.5)
        requested_urls(driver)
        api_headers = [h for u, h in all_requests[mark:] if "/api/v1/" in u]
        check(api_headers and all(h.get("Authorization") == "Bearer " + cluster.read_token
                                  for h in api_headers),
              "running: API requests carry Authorization: Bearer (%d in 2.5 s)" % len(api_headers))
        worker.send_signal(signal.SIGCONT)
        grew = eventually(lambda: (chart_points(driver, "chart-return") or [0])[0] > before, 300)
        check(grew, "running: the chart grew past %d points" % before)
        if not eventually(lambda: cluster.experiment(running)["state"] == "SUCCEEDED", 300, 0.5):
            fatal("experiment %s did not succeed: %s" % (running, cluster.experiment(running)))
        stopped = eventually(lambda: driver.execute_script(
            "return document.body.dataset.polling === 'no'"), 30)
        check(stopped, "running: polling stops once it has ended")
        evaluation = cluster.get("/api/v1/experiments/%s/evaluations" % running)["evaluations"][0]
        n = check_curves(driver, cluster, running, "ended", evaluation)
        check(n == CONFIG_RUNNING["training"]["max_batches"], "ended: %d batches" % n)
        check_evaluation_tables(driver, evaluation, "ended")
        check_page(driver, cluster, running, "ended")
        # No request once polling has stopped.
        requested_urls(driver)
        time.sleep(3)
        late = requested_urls(driver)
        check(not late, "ended: no request after polling stopped %s" % (late if late else ""))
        # An id that is not there: the error is shown and polling stops (nothing else runs).
        driver.get(cluster.url("/#exp-000000000000"))
        shown = eventually(lambda: driver.execute_script(
            "const p = document.getElementById('detail-error');"
            "return !p.hidden && document.body.dataset.polling === 'no' && p.textContent"), 20)
        check(bool(shown) and "RESOURCE_DOES_NOT_EXIST" in shown,
              "an unknown experiment: %r shown, polling stopped" % shown)
        # A fragment that is not an id (bad percent-encoding, or not an id's characters) is
        # reported and the list still shows (an exception here once left the page blank).
        console_errors(driver)  # drained: the unknown id's 404 above is logged as an error
        for bad in ("exp-%zz", "%E0%A4%A", "a" * 5000):
            driver.get("about:blank")  # a fresh load, not a fragment change on the same page
            driver.get(cluster.url("/#" + bad))
            said = eventually(lambda: driver.execute_script(
                "const p = document.getElementById('list-error');"
                "return !p.hidden && document.querySelectorAll('#experiments tbody tr').length > 0"
                " && p.textContent"), 20)
            check(bool(said) and "not a valid experiment id" in said,
                  "fragment %r: %r shown with the list" % (bad[:20], said))
            errors = console_errors(driver)
            check(not errors, "fragment %r: no console errors %s" % (bad[:20], errors or ""))
        # The network check can fail: a request for another host (from a page without the
        # dashboard's Content-Security-Policy, which would refuse it) is in the log (and, by the
        # resolver rule, goes nowhere).
        driver.get("data:text/html,<img src='http://outside.invalid/probe.png'>")
        time.sleep(1)
        requested_urls(driver)
        check(any(u.startswith("http://outside.invalid/") for u in all_urls),
              "a request for another host is seen by the network check")
    finally:
        driver.quit()
        cluster.stop()
    if failures:
        fatal("%d checks failed: %s" % (len(failures), "; ".join(failures)))
    print("dashboard_test: all checks passed; screenshots in " + args.out)


if __name__ == "__main__":
    main()
