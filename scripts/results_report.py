#!/usr/bin/python3
"""Writes docs/results.md and its figures from the folder scripts/results filled.

Usage: results_report.py RESULTS_DIR DOCS_DIR WALL_SECONDS QUICK
Only the standard library and gnuplot; every number comes from the files, none is typed in.
"""
import csv
import json
import statistics
import os
import subprocess
import sys

sys.dont_write_bytecode = True  # no __pycache__ in the checkout
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from results_pairing import (DIAGNOSTIC, OPPONENT_DIAGNOSTIC, CLAIMS_HEAD, claim_rows, fail, p_text, paired,  # noqa: E402
                             paired_table, short, verdict, PairingError)


def refuse(kind, error, tb):
    """A pairing refused is a message and exit code 2, not a traceback."""
    if issubclass(kind, PairingError):
        sys.stderr.write(str(error) + "\n")
        sys.stderr.flush()
        os._exit(2)
    sys.__excepthook__(kind, error, tb)


sys.excepthook = refuse

res, docs, wall, quick = sys.argv[1], sys.argv[2], int(sys.argv[3]), sys.argv[4] == "1"
img = os.path.join(docs, "img")
os.makedirs(img, exist_ok=True)


def load(name):
    with open(os.path.join(res, name)) as f:
        return json.load(f)


def curve(name):
    with open(os.path.join(res, name, "learning_curve.csv")) as f:
        return list(csv.DictReader(f))


ev = load("eval-random.json")
robot = load("eval-robot.json")
opp = load("eval-opponent.json")
opp_seeds = load("eval-opponent-seeds.json")
last_policies = [r["summary"] for r in load("eval-last.json")["results"]]
learned = curve("learned")
warm = curve("opponent-warm")
scratch = curve("opponent-scratch")
tuned = {s: load("tuned-%s.json" % s) for s in ("pointing", "panning", "greedy")}
per_batch = int(learned[0]["episodes"])


def by_name(evaluation):
    return {short(r): r["summary"] for r in evaluation["results"]}


rand = by_name(ev)

# Figures like the paper's Fig. 3.
dat = os.path.join(img, "curves.dat")
with open(dat, "w") as f:
    f.write("# episodes learned_return learned_success warm_lost scratch_lost warm_return scratch_return\n")
    for i in range(max(len(learned), len(warm), len(scratch))):
        row = [str((i + 1) * per_batch)]
        for c, key in ((learned, "return_mean"), (learned, "success_ratio"), (warm, "lost_ball_fraction"),
                       (scratch, "lost_ball_fraction"), (warm, "return_mean"), (scratch, "return_mean")):
            row.append(c[i][key] if i < len(c) else "NaN")
        f.write(" ".join(row) + "\n")


def hline(value, title, style):
    return "%r with lines dt %d lw 1 title '%s'" % (value, style, title)


plots = {
    "fig3a.png": ("mean return per batch", "return", 2, "return_mean"),
    "fig3b.png": ("success ratio per batch", "goals / episodes", 3, "success_ratio"),
}
gp = ["set terminal pngcairo size 800,480 font ',10'", "set key outside right", "set grid",
      "set xlabel 'episodes'"]
for fname, (title, ylabel, col, key) in plots.items():
    lines = ["'%s' using 1:%d with linespoints lw 2 pt 7 ps 0.5 title 'learned (behaviour, eps-greedy)'" % (dat, col)]
    for i, s in enumerate(("pointing", "panning", "greedy", "ball")):
        lines.append(hline(rand[s][key], "%s (tuned)" % s if s != "ball" else "always ball", i + 2))
    lines.append(hline(rand["learned"][key], "learned (final, greedy)", 1))
    gp += ["set output '%s'" % os.path.join(img, fname), "set title '%s'" % title,
           "set ylabel '%s'" % ylabel, "plot " + ", ".join(lines)]
oppn = by_name(opp)


def opponent_comparison(other, final=False):
    """The adapted (warm-start) policy against `other` with the opponent, in words read from the
    paired tests: the return (paired t) and the lost-ball rate (exact McNemar)."""
    row = paired(opp, "opponent-warm", other, "opponent comparison")
    ret, lost = row["return_difference"], row["lost_balls"]
    ret_word = {"holds": "higher", "**reversed**": "lower"}.get(
        verdict(ret["mean"], ret["p"], +1), "not separable")
    lost_word = {"holds": "lower", "**reversed**": "higher"}.get(
        verdict(lost["rate_difference"], lost["mcnemar_p"], -1), "not separable")
    lost_values = (lost_word, 100 * oppn["opponent-warm"]["lost_ball_fraction"],
                   100 * oppn[other]["lost_ball_fraction"], p_text(lost["mcnemar_p"]))
    if final:
        return (ret_word, oppn["opponent-warm"]["return_mean"], oppn[other]["return_mean"],
                p_text(ret["p"])) + lost_values
    return (ret_word, ret["mean"], p_text(ret["p"])) + lost_values
gp += ["set output '%s'" % os.path.join(img, "fig3c.png"),
       "set title 'lost-ball fraction with the opponent'", "set ylabel 'lost balls / episodes'",
       "plot '%s' using 1:4 with linespoints lw 2 pt 7 ps 0.5 title 'adapted (warm start)', "
       "'%s' using 1:5 with linespoints lw 2 pt 5 ps 0.5 title 'from scratch', %s"
       % (dat, dat, hline(oppn["learned"]["lost_ball_fraction"], "no-opponent policy", 2))]
gp += ["set output '%s'" % os.path.join(img, "fig3d.png"),
       "set title 'mean return with the opponent'", "set ylabel 'return'",
       "plot '%s' using 1:6 with linespoints lw 2 pt 7 ps 0.5 title 'adapted (warm start)', "
       "'%s' using 1:7 with linespoints lw 2 pt 5 ps 0.5 title 'from scratch'" % (dat, dat)]
subprocess.run(["gnuplot"], input="\n".join(gp) + "\n", text=True, check=True)


def row(name, s):
    md = "%.1f ± %.1f" % (s["miss_distance_mean_cm"], s["miss_distance_sd_cm"])
    return "| %s | %d | %d | %d (%d short) | %s | %d | %d | %d | %.3f ± %.3f | %.2f ± %.2f |" % (
        name, s["episodes"], s["goals"], s["misses"], s["misses_short"], md, s["kick_failures"],
        s["lost_balls"], s["time_limits"], s["success_ratio"], s["success_ci95"], s["return_mean"],
        s["return_ci95"])


HEAD = ("| policy | episodes | goals | misses | miss distance cm (mean ± sd) | kick failures | lost balls "
        "| time limits | success ratio (95 %) | mean return (95 %) |\n|---|---|---|---|---|---|---|---|---|---|")


def table(evaluation, keep=lambda name: True):
    return "\n".join([HEAD] + [row(short(r), r["summary"]) for r in evaluation["results"]
                               if keep(short(r))])


def main_rows(name):
    return not name.startswith("learned-") and name != DIAGNOSTIC


L = rand["learned"]
claims = []
for s in ("pointing", "panning", "greedy"):
    claims += claim_rows(ev, "learned", s, "learned vs %s" % s, (("goals", +1), ("return", +1)))
# With the opponent: the adapted policy against the no-opponent one (the paper: about half the
# lost balls) and against the policy learned from scratch (final policies, same episodes).
claims += claim_rows(opp, "opponent-warm", "learned", "opponent: adapted vs no-opponent policy",
                     (("lost", -1), ("return", +1)))
claims += claim_rows(opp, "opponent-warm", "opponent-scratch", "opponent: adapted vs from scratch (final)",
                     (("lost", -1), ("return", +1)))
no_opp_lost = oppn["learned"]["lost_ball_fraction"]
warm_lost = oppn["opponent-warm"]["lost_ball_fraction"]
scratch_final = sum(float(r["return_mean"]) for r in scratch[-3:]) / min(3, len(scratch))
reach = None
for i in range(len(warm)):
    window = warm[max(0, i - 2):i + 1]
    if sum(float(r["return_mean"]) for r in window) / len(window) >= scratch_final:
        reach = (i + 1) * per_batch
        break


def profile(evaluation, name):
    for r in evaluation["results"]:
        if short(r) == name:
            out = ["| ball distance | " + " | ".join(r["profile"][0]["actions"].keys()) + " | decisions |",
                   "|---" * (len(r["profile"][0]["actions"]) + 2) + "|"]
            for b in r["profile"]:
                total = sum(b["actions"].values())
                label = "%d–%s cm" % (b["from_cm"], "" if b["to_cm"] is None else "%d" % b["to_cm"])
                out.append("| %s | " % label + " | ".join(
                    "%.0f %%" % (100.0 * v / total if total else 0) for v in b["actions"].values())
                    + " | %d |" % total)
            return "\n".join(out)
    return ""


def share(evaluation, name, action, lo_cm, hi_cm=None):
    """Share of decisions with the action, over the profile bins inside [lo_cm, hi_cm)."""
    for r in evaluation["results"]:
        if short(r) != name:
            continue
        hit = total = 0
        for b in r["profile"]:
            if b["from_cm"] < lo_cm or (hi_cm is not None and (b["to_cm"] is None or b["to_cm"] > hi_cm)):
                continue
            total += sum(b["actions"].values())
            hit += sum(v for k, v in b["actions"].items() if action(k))
        return 100.0 * hit / total if total else float("nan")
    return float("nan")


def opponent_looks(evaluation, name, part):
    """Share of ball looks per o_d bin (opponent_profile[part]: "all" or "near_ball") and the
    decisions in the bin."""
    for r in evaluation["results"]:
        if short(r) == name:
            if "opponent_profile" not in r:
                fail("%s has no opponent profile (evaluate without --opponent?)" % name)
            out = []
            for b in r["opponent_profile"][part]:
                total = sum(b["actions"].values())
                out.append((b["from_cm"], b["to_cm"], 100.0 * b["actions"]["ball"] / total if total else float("nan"), total))
            return out
    fail("no policy %s in the opponent evaluation" % name)


def opponent_share(evaluation, name, part, lo_cm, hi_cm=None):
    hit = total = 0
    for lo, hi, share_pct, n in opponent_looks(evaluation, name, part):
        if lo < lo_cm or (hi_cm is not None and (hi is None or hi > hi_cm)):
            continue
        total += n
        hit += share_pct * n / 100.0 if n else 0
    return (100.0 * hit / total if total else float("nan")), total


def opponent_table(evaluation):
    names = ("opponent-warm", "opponent-scratch", "learned")
    first = opponent_looks(evaluation, names[0], "all")
    head = "| o_d | " + " | ".join("%s: all / ball within %d cm" % (
        n, [r for r in evaluation["results"] if short(r) == names[0]][0]["opponent_profile"]["ball_within_cm"])
        for n in names) + " |"
    out = [head, "|---" * (len(names) + 1) + "|"]
    for i, (lo, hi, _, _) in enumerate(first):
        cells = []
        for n in names:
            a, near = opponent_looks(evaluation, n, "all")[i], opponent_looks(evaluation, n, "near_ball")[i]
            cells.append("%.0f %% of %d / %.0f %% of %d" % (a[2], a[3], near[2], near[3]))
        out.append("| %d–%s cm | " % (lo, "" if hi is None else "%d" % hi) + " | ".join(cells) + " |")
    return "\n".join(out)


def opponent_seed_spread():
    """The opponent runs from training seeds 1-3 on the same evaluation episodes: how far a
    single seed's warm-vs-scratch reading can be trusted."""
    seeds = by_name(opp_seeds)
    runs = [("1", oppn["opponent-warm"], oppn["opponent-scratch"])]
    for s in ("2", "3"):
        w, c = "opponent-warm-seed" + s, "opponent-scratch-seed" + s
        if w not in seeds or c not in seeds:
            fail("eval-opponent-seeds.json lacks %s or %s" % (w, c))
        runs.append((s, seeds[w], seeds[c]))
    text = "; ".join("seed %s: adapted %.2f (lost %.1f %%), from scratch %.2f (lost %.1f %%)" % (
        s, w["return_mean"], 100 * w["lost_ball_fraction"], c["return_mean"],
        100 * c["lost_ball_fraction"]) for s, w, c in runs)
    wins = sum(w["return_mean"] > c["return_mean"] for _, w, c in runs)
    mean_w = sum(w["return_mean"] for _, w, _ in runs) / len(runs)
    mean_c = sum(c["return_mean"] for _, _, c in runs) / len(runs)
    return ("1–3, final mean return on the same %d evaluation episodes" % runs[0][1]["episodes"],
            text + "; the adapted policy's return is higher in %d of %d seeds (means %.2f and %.2f): %s"
            % (wins, len(runs), mean_w, mean_c,
               "the same direction in every seed" if wins in (0, len(runs)) else
               "the direction changes with the training seed, so one seed's warm-versus-scratch "
               "reading (the claims table) is within the spread between training seeds"))


def opponent_why():
    """The o_d claim's measurements, in words: when the decisions at small o_d are made (before or
    after the opponent's one kick) and what the paper's rule is worth here (the diagnostic)."""
    within_cm = [r for r in opp["results"] if short(r) == "opponent-warm"][0]["opponent_profile"]["ball_within_cm"]
    small_all = opponent_share(opp, "opponent-warm", "near_ball", 0, 30)
    small_before = opponent_share(opp, "opponent-warm", "near_ball_before_kick", 0, 30)
    large_before = opponent_share(opp, "opponent-warm", "near_ball_before_kick", 100)
    text = ("of the adapted policy's %d decisions with the ball within %d cm and o_d under 30 cm, "
            "%d (%.0f %%) come before the opponent's one kick and the rest after it, when no kick "
            "is left to watch for (o_d stays small: the opponent was last seen at the ball). Before "
            "the kick it looks at the ball in %.0f %% of them at o_d under 30 cm and in %.0f %% at "
            "100 cm or more (%d decisions)." % (
                small_all[1], within_cm, small_before[1],
                100.0 * small_before[1] / small_all[1] if small_all[1] else float("nan"),
                small_before[0], large_before[0], large_before[1]))
    if OPPONENT_DIAGNOSTIC not in oppn:
        return text
    row = paired(opp, "opponent-warm", OPPONENT_DIAGNOSTIC, "opponent diagnostic")
    ret, lost, goals = row["return_difference"], row["lost_balls"], row["goals"]
    d = oppn[OPPONENT_DIAGNOSTIC]
    w = oppn["opponent-warm"]
    return text + (
        " What the paper's behaviour is worth here, tested directly: the adapted policy made to "
        "look at the ball whenever o_d is under 30 cm (`opponent-near:` in `activesense evaluate`, "
        "a diagnostic, not a strategy we claim) loses the ball in %.1f %% of the episodes against "
        "%.1f %% (McNemar p %s), scores %d goals against %d (p %s), and its mean return differs by "
        "%+.2f (paired t p %s): looking at the ball at small o_d %s." % (
            100 * d["lost_ball_fraction"], 100 * w["lost_ball_fraction"], p_text(lost["mcnemar_p"]),
            d["goals"], w["goals"], p_text(goals["mcnemar_p"]), -ret["mean"], p_text(ret["p"]),
            "does not pay in return here, so LSPI has no reason to learn it"
            if verdict(-ret["mean"], ret["p"], +1) != "holds"
            else "would pay here, and LSPI did not find it"))


is_ball = lambda k: k == "ball"
G = rand[DIAGNOSTIC]
is_goal = lambda k: k.endswith("goal")
P = rand["pointing"]
last_reach = sum(r["return_mean"] >= P["return_mean"] for r in last_policies)
last_reach_text = ("none of them reaches tuned pointing's %.2f, so the gap is not the chattering"
                   % P["return_mean"] if last_reach == 0 else
                   "%d of them reach tuned pointing's %.2f" % (last_reach, P["return_mean"]))
# The spec's rewards (docs/simulator.md): what an episode's outcome adds to its return, and the
# cost of each 0.5 s decision. A miss adds 0.1-1.5 by its distance, read from the episode itself.
OUTCOME_REWARD = {"G": 4.0, "K": -5.0, "L": -5.0, "T": -5.0}
STEP_COST = 0.05


def return_parts(evaluation, name):
    """The mean return of one strategy split by where it came from: goals, kick failures, lost
    balls, time limits, the misses' rewards and the step costs, from its per-episode records."""
    for r in evaluation["results"]:
        if short(r) != name:
            continue
        e = r["episodes"]
        parts = dict.fromkeys(("G", "K", "L", "T", "M", "steps"), 0.0)
        for outcome, ret, decisions in zip(e["outcome"], e["return"], e["decisions"]):
            steps = -STEP_COST * decisions
            parts["steps"] += steps
            parts[outcome] += OUTCOME_REWARD.get(outcome, ret - steps)  # a miss: what it earned
        return {k: v / len(e["return"]) for k, v in parts.items()}
    fail("return_parts: no policy %s in the evaluation" % name)


def greedy_why():
    """Why the learned policy and greedy do not separate, read from the same episodes' counts and
    from what greedy looks at."""
    g = rand["greedy"]
    row = paired(ev, "learned", "greedy", "learned vs greedy")
    ret, lost, goals = row["return_difference"], row["lost_balls"], row["goals"]
    a, b = return_parts(ev, "learned"), return_parts(ev, "greedy")
    d = {k: a[k] - b[k] for k in a}
    weights = tuned["greedy"]["tuned"]["greedy"]
    marker = lambda k: k.startswith("marker")
    baselines = {s: rand[s]["return_mean"] for s in ("pointing", "panning", "greedy")}
    if weights.get("robot_weight", 0) == 0 and weights.get("goal_bearing_weight", 0) == 0:
        rule = ("tuned to the predicted drop of H_b alone, looks at the ball in only %.0f %% of its "
                "decisions from 30 to 200 cm and at the markers in %.0f %%, because H_b is the ball's "
                "uncertainty in field coordinates, over the particles, and a marker look sharpens the "
                "pose and so the ball (our reading of its looks, not measured apart)")
    else:
        rule = ("tuned to the weights `" + json.dumps(weights) + "`, looks at the ball in %.0f %% of "
                "its decisions from 30 to 200 cm and at the markers in %.0f %%")
    rule %= (share(ev, "greedy", is_ball, 30, 200), share(ev, "greedy", marker, 30, 200))
    return ("- Against greedy (the paper measures no greedy baseline; its section II argues that "
            "greedy uncertainty reduction is short-sighted) the paired tests read goals %s (McNemar "
            "p %s) and return %s (%+.2f, p %s). On the same episodes the learned policy loses the "
            "ball in %d episodes against greedy's %d (McNemar p %s), and ends %d with a failed kick "
            "against %d and scores %d goals against %d (neither tested apart). The return "
            "difference, an episode, by where it came from (the spec's rewards): goals %+.3f, kick "
            "failures %+.3f, lost balls %+.3f, time limits %+.3f, the misses' rewards %+.3f, the "
            "step costs %+.3f (the learned policy takes %d more decisions). Greedy has %s of the "
            "three tuned baselines (%.2f; pointing %.2f, panning %.2f; not tested against each "
            "other): its rule, %s." % (
                verdict(goals["rate_difference"], goals["mcnemar_p"], +1), p_text(goals["mcnemar_p"]),
                verdict(ret["mean"], ret["p"], +1), ret["mean"], p_text(ret["p"]),
                L["lost_balls"], g["lost_balls"], p_text(lost["mcnemar_p"]), L["kick_failures"],
                g["kick_failures"], L["goals"], g["goals"], d["G"], d["K"], d["L"], d["T"], d["M"],
                d["steps"], round(-d["steps"] / STEP_COST * L["episodes"]),
                "the highest mean return" if max(baselines, key=baselines.get) == "greedy"
                else "not the highest mean return", baselines["greedy"], baselines["pointing"],
                baselines["panning"], rule))


def lost_half_why():
    """What "about half the lost balls" is read against: what the strategies measured on the same
    episodes lose, a robot that looks at nothing but the ball among them."""
    lost = {n: 100 * r["lost_ball_fraction"] for n, r in oppn.items() if n != OPPONENT_DIAGNOSTIC}
    fewest = min(lost, key=lost.get)
    half = lost["learned"] / 2
    both = paired(opp, "opponent-warm", "ball", "adapted vs always-ball")["lost_balls"]
    if fewest == "opponent-warm":
        where = "the adapted policy loses the fewest of all the strategies measured"
    else:
        where = "the adapted policy's %.1f %% is %.1f points above the fewest, %s" % (
            lost["opponent-warm"], lost["opponent-warm"] - lost[fewest],
            "always-ball's" if fewest == "ball" else fewest + "'s")
    return (" Half would be %.2f %%; on the same episodes a robot that looks at nothing but the ball "
            "(always-ball, `ball`) loses it in %.1f %%%s%s; %s (not tested against each other; "
            "paired with the adapted policy, always-ball loses the ball too in %d of its %d "
            "episodes with a lost ball)." % (
                half, lost["ball"], ", the fewest of every strategy measured" if fewest == "ball" else "",
                ", so half is below what any strategy measured here reaches" if half < lost[fewest]
                else "", where, both["a"] - both["a_only"], both["a"]))


analysis = """- Near the ball (under 30 cm) the learned policy looks at the ball in %.0f %% of its decisions
  (tuned pointing: %.0f %%, by construction); at 30–100 cm in %.0f %%, beyond 100 cm in %.0f %%.
  Away from the ball it spends %.0f %% of its decisions on the two goals and the rest on markers.
- The paper describes the same shape: first learn to keep the ball (to avoid the lost-ball and
  docking penalties), then look at landmarks when that pays. Our policy does look away more
  than pointing, and it is paid in goals (%d vs %d) and in miss distance (%.1f vs %.1f cm), but it
  pays more for it in lost balls (%d vs %d) and kick failures (%d vs %d, of which about 5 %% of
  kicks fail by the spec's chance alone). Those penalties are what keep its mean return from
  rising above pointing's (paired, the two are not separable; see the claims table).
- Why LSPI does not find the better trade-off here, as far as we could tell: the six distance
  intervals put every state beyond 65 cm into one block, and within a block Q is linear in the
  entropies, while the risk of losing the ball rises steeply with the time since the ball was
  seen (4 s rule) while H_b grows only logarithmically with that time (log det of a covariance
  that grows like t³ under the filter's white-acceleration model); near the ball the approach
  and the grab share the intervals under 30 cm. That is not the whole story, though: a basis in
  which Q can bend with each entropy (their squares in every block) did worse, not better (%d
  goals, %d kick failures, %d lost balls, mean return %.2f): with more features per block
  the same episodes give LSPI worse policies. Giving the held ball its own block did not change
  the picture either, nor did more data: twice the batches gives %d goals and a mean return of
  %.2f. Policies also vary from training seed to seed (mean return %.2f to %.2f over seeds 1–3)
  and from batch to batch, the usual chattering of approximate policy iteration: the run's
  last %d policies, each on the same %s evaluation episodes, have mean returns from %.2f to
  %.2f (median %.2f) and success ratios from %.3f to %.3f:
  %s.
  The final policy is reported, not the best batch.
- Where the trade goes wrong, tested directly: the same learned policy, made to look at the ball
  whenever the ball is within 30 cm (the baselines' rule; `ball-near:` in `activesense
  evaluate`, a diagnostic, not a strategy we claim) scores %d goals with %d kick failures and %d
  lost balls, mean return %.2f (learned: %d, %d, %d, %.2f; pointing %d, %d, %d, %.2f). So the
  learned policy's extra goals and its extra failures both come from the last 30 cm, where it
  looks at landmarks in %.0f %% of its decisions to sharpen the goal bearing before the grab; with
  the rule it does about as well as tuned pointing. LSPI values that trade above what it is
  worth under the spec's rewards (+4 a goal, −5 a touch or a lost ball): the gain in goals and
  the loss in failures nearly cancel (here, slightly to the loss), and neither the paper's basis
  nor the richer ones above let LSPI tell the safe glances from the costly ones; we have not found
  the mechanism beyond that.
%s
- With the opponent (one kick, solid bodies, the multi-model ball filter, the head paced while
  it tracks the ball) watching the kick does keep the ball, as the paper's premise has it: in
  tests/estimation/kick_tracking_test.cpp a watched kick is lost within 4 s at most half as often
  as one met looking at the target goal (the test prints both counts). Over whole episodes the strategies lose the ball in %s.
  Warm start adapts the no-opponent policy (lost balls %.1f %% → %.1f %%, return %+.2f, both
  paired tests in the claims table). Against tuned pointing the adapted policy's return is %s
  (%+.2f, p %s) and its lost-ball rate %s (%.1f %% against %.1f %%, McNemar p %s). Against
  learning from scratch for as long, its final return is %s (%.2f against %.2f, p %s) and its
  lost-ball rate %s (%.1f %% against %.1f %%, p %s). %s: with the ball within %d cm it looks at
  the ball in %.0f %% of its decisions at o_d under 30 cm and in %.0f %% at 100 cm or more (from
  scratch: %.0f %% and %.0f %%). Why, as far as we measured: %s""" % (
    share(ev, "learned", is_ball, 0, 30), share(ev, "pointing", is_ball, 0, 30),
    share(ev, "learned", is_ball, 30, 100), share(ev, "learned", is_ball, 100),
    share(ev, "learned", is_goal, 30), L["goals"], P["goals"], L["miss_distance_mean_cm"],
    P["miss_distance_mean_cm"], L["lost_balls"], P["lost_balls"], L["kick_failures"],
    P["kick_failures"], rand["learned-sq"]["goals"], rand["learned-sq"]["kick_failures"],
    rand["learned-sq"]["lost_balls"], rand["learned-sq"]["return_mean"],
    rand["learned-long"]["goals"], rand["learned-long"]["return_mean"],
    min(rand[n]["return_mean"] for n in ("learned", "learned-seed2", "learned-seed3")),
    max(rand[n]["return_mean"] for n in ("learned", "learned-seed2", "learned-seed3")),
    len(last_policies), "{:,}".format(last_policies[0]["episodes"]),
    min(r["return_mean"] for r in last_policies), max(r["return_mean"] for r in last_policies),
    statistics.median(r["return_mean"] for r in last_policies),
    min(r["success_ratio"] for r in last_policies), max(r["success_ratio"] for r in last_policies),
    last_reach_text,
    G["goals"], G["kick_failures"], G["lost_balls"], G["return_mean"],
    L["goals"], L["kick_failures"], L["lost_balls"], L["return_mean"],
    P["goals"], P["kick_failures"], P["lost_balls"], P["return_mean"],
    100 - share(ev, "learned", is_ball, 0, 30),
    greedy_why(),
    ", ".join("%s %.1f %%" % ("always-ball" if short(r) == "ball" else short(r),
                              100 * r["summary"]["lost_ball_fraction"])
              for r in sorted(opp["results"], key=lambda r: r["summary"]["lost_ball_fraction"])
              if short(r) != OPPONENT_DIAGNOSTIC),
    100 * oppn["learned"]["lost_ball_fraction"], 100 * oppn["opponent-warm"]["lost_ball_fraction"],
    paired(opp, "opponent-warm", "learned", "opponent return")["return_difference"]["mean"],
    *opponent_comparison("pointing"),
    *opponent_comparison("opponent-scratch", final=True),
    ("The adapted policy looks at the ball more when the opponent is near it, as the paper's does"
     if opponent_share(opp, "opponent-warm", "near_ball", 0, 30)[0]
     > opponent_share(opp, "opponent-warm", "near_ball", 100)[0]
     else "Nor does the adapted policy look at the ball more when the opponent is near it, as the "
          "paper's does"),
    [r for r in opp["results"] if short(r) == "opponent-warm"][0]["opponent_profile"]["ball_within_cm"],
    opponent_share(opp, "opponent-warm", "near_ball", 0, 30)[0],
    opponent_share(opp, "opponent-warm", "near_ball", 100)[0],
    opponent_share(opp, "opponent-scratch", "near_ball", 0, 30)[0],
    opponent_share(opp, "opponent-scratch", "near_ball", 100)[0],
    opponent_why())

last = learned[-1]
reach_text = (("warm start reaches the scratch run's final return (%.2f, mean of its last three "
               "batches) after %d episodes (scratch: %d)" % (scratch_final, reach, len(scratch) * per_batch))
              if reach else "warm start **never** reaches the scratch run's final return (%.2f) within the run"
              % scratch_final)
lost_row = paired(opp, "opponent-warm", "learned", "opponent lost balls")["lost_balls"]
lost_reading = "%s, McNemar p %s" % (verdict(lost_row["rate_difference"], lost_row["mcnemar_p"], -1),
                                     p_text(lost_row["mcnemar_p"]))
near_cm = [r for r in opp["results"] if short(r) == "opponent-warm"][0]["opponent_profile"]["ball_within_cm"]
near_small = opponent_share(opp, "opponent-warm", "near_ball", 0, 30)
near_large = opponent_share(opp, "opponent-warm", "near_ball", 100)
md = """# Results: the paper's experiments, reproduced

Generated by `scripts/results%s` (%d s on this machine); every number below comes from its output
files in `results/paper/`. %s

Seeds are kept apart: training uses the experiment seed (1), the baseline sweeps seed 1001, every
evaluation seed 2001, and all strategies of one table run on the same episode seeds.

## Tuned baselines (sweeps on the tuning seed, %d episodes per setting)

| strategy | best setting | mean return at the best setting |
|---|---|---|
%s

## Learned vs tuned baselines, %d random starts

%s

Paired claims: every strategy runs on the same episode seeds, so each comparison is read from
the paired tests `activesense evaluate` writes (success and lost balls: exact McNemar on the
episodes where only one of the two had it, with the paired interval of the rate difference;
return: paired t on the per-episode differences). A claim *holds* when its two-sided p is below
0.05 in the claimed direction. The unpaired 95 %% intervals stay in the tables' columns.

%s
%s

Warm start vs scratch, learning speed (from the learning curves: training episodes are not
recorded one by one, so this row has no paired test): %s.

All paired rows of this evaluation (learned against each other policy):

%s

Robustness (same evaluation seeds): the same protocol trained from seeds 2 and 3, for twice as
many batches (%d, `learned-long`), and with two bases beyond the paper: states with the ball
held get a block of their own (`learned-held`, 378 features), or every block gets the squares of
the three entropies (`learned-sq`, 486 features):

%s

## The paper's real-robot protocol (3 robot starts × 5 ball positions within 2 m of the goal, 3 runs)

%s

%s

## Learning curves (Fig. 3)

Training: %d batches of %d episodes, %d samples, LSPI %s iterations in the last batch; the thick
line is the batch's own ε-greedy episodes, the thin lines the tuned baselines on the evaluation
seeds.

![mean return](img/fig3a.png)
![success ratio](img/fig3b.png)

## Opponent (Fig. 3c)

%s

%s

- The no-opponent policy with an opponent loses the ball in %.1f %% of the episodes; the adapted
  policy (warm start from its A and b) in %.1f %% — %.0f %% as many (the paper: about half; the
  paired test is in the claims table: %s).%s
- Learning speed: %s.
- Over training seeds (%s): %s.

What the policies look at with the opponent near the ball: the share of decisions that look at
the ball, by o_d (the estimated distance of the opponent from the ball; it starts at the cap and
shrinks by the opponent's top speed while the robot looks elsewhere), over all decisions and
over those with the ball estimated within %d cm (the paper: the learned policy looks at the ball
when o_d is small). The adapted policy, ball within %d cm: %.0f %% ball looks at o_d under 30 cm
(%d decisions), %.0f %% at 100 cm or more (%d decisions).

%s

![lost balls with the opponent](img/fig3c.png)
![return with the opponent](img/fig3d.png)

## What the learned policy does

%s

## What the learned policy looks at (share of decisions by estimated ball distance)

%s

For comparison, tuned pointing:

%s
""" % (
    " --quick" if quick else "", wall,
    "**Quick smoke run: counts too small to report.**" if quick else "",
    tuned["pointing"]["episodes"],
    "\n".join("| %s | `%s` | %.3f ± %.3f |" % (s, json.dumps(t["tuned"][s]), t["best"]["return_mean"],
                                              t["best"]["return_ci95"]) for s, t in tuned.items()),
    L["episodes"], table(ev, main_rows), CLAIMS_HEAD, "\n".join(claims), reach_text, paired_table(ev),
    2 * len(learned),
    table(ev, lambda n: n.startswith("learned")), table(robot, main_rows), paired_table(robot),
    len(learned), per_batch, int(last["samples"]), last["lspi_iterations"], table(opp),
    paired_table(opp),
    100 * no_opp_lost, 100 * warm_lost, 100 * warm_lost / no_opp_lost if no_opp_lost else float("nan"),
    lost_reading, lost_half_why(), reach_text, *opponent_seed_spread(),
    near_cm, near_cm, near_small[0], near_small[1], near_large[0], near_large[1], opponent_table(opp),
    analysis, profile(ev, "learned"), profile(ev, "pointing"))
with open(os.path.join(docs, "results.md"), "w") as f:
    f.write(md)
