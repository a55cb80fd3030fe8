#!/usr/bin/python3
"""The paired reading of `activesense evaluate --json` files for results_report.py: finds the
paired row of two strategies (turning it when evaluate wrote it the other way round), refuses
rows whose strategies are not the same episodes, and formats the claims and paired tables.
The statistics themselves are evaluate's (common/evaluation/paired.cpp); nothing is recomputed.
"""
import os


class PairingError(Exception):
    pass


def fail(message):
    raise PairingError("results_report.py: " + message)


DIAGNOSTIC = "diagnostic: learned, ball within 30 cm"
OPPONENT_DIAGNOSTIC = "diagnostic: adapted, ball while o_d < 30 cm"


def short(p):
    p = p["policy"]
    if p.startswith("ball-near:"):
        return DIAGNOSTIC
    if p.startswith("opponent-near:"):
        return OPPONENT_DIAGNOSTIC
    if p.endswith(".json"):
        return os.path.basename(os.path.dirname(p))
    return p


def paired(evaluation, a, b, what):
    """The paired row of a against b from `activesense evaluate --json` (written the other way
    round, turned: differences negated, a and b swapped). Refuses rows whose two strategies are
    not the same episodes: the pairing must have been done on equal seeds, never assumed."""
    results = {short(r): r for r in evaluation["results"]}
    for name in (a, b):
        if name not in results:
            fail("%s: no policy %s in the evaluation" % (what, name))
        if "episodes" not in results[name]:
            fail("%s: %s has no per-episode records (an evaluate from before paired statistics?)"
                 % (what, name))
    sa, sb = results[a]["episodes"]["seed"], results[b]["episodes"]["seed"]
    if len(sa) != len(sb):
        fail("%s: %s has %d episodes and %s %d; refused for pairing" % (what, a, len(sa), b, len(sb)))
    if sa != sb:
        i = next(i for i in range(len(sa)) if sa[i] != sb[i])
        fail("%s: episode %d of %s has seed %s and of %s %s; refused for pairing"
             % (what, i, a, sa[i], b, sb[i]))
    for row in evaluation.get("paired", []):
        if short({"policy": row["a"]}) == a and short({"policy": row["b"]}) == b:
            out = row
            break
        if short({"policy": row["a"]}) == b and short({"policy": row["b"]}) == a:
            out = turned(row)
            break
    else:
        fail("%s: evaluate paired no rows of %s and %s (it pairs its first policy with the others)"
             % (what, a, b))
    if out["episodes"] != len(sa):
        fail("%s: the paired row counts %d episodes, the records %d" % (what, out["episodes"], len(sa)))
    return out


def turned(row):
    def flip(part, key):
        p = dict(part)
        p[key] = -p[key]
        if p.get("ci95"):
            p["ci95"] = [-p["ci95"][1], -p["ci95"][0]]
        if "a" in p:
            p["a"], p["b"] = p["b"], p["a"]
            p["a_only"], p["b_only"] = p["b_only"], p["a_only"]
        return p
    return dict(row, a=row["b"], b=row["a"], return_difference=flip(row["return_difference"], "mean"),
                goals=flip(row["goals"], "rate_difference"),
                lost_balls=flip(row["lost_balls"], "rate_difference"))


def ci_text(ci, scale=1.0, fmt="%.2f"):
    return "–" if not ci else "[" + fmt % (scale * ci[0]) + ", " + fmt % (scale * ci[1]) + "]"


def p_text(p):
    return "–" if p is None else ("%.2g" % p if p >= 1e-4 else "%.1e" % p)


ALPHA = 0.05


def verdict(diff, p, better):
    """holds: significant (two-sided p < 0.05) in the claimed direction; reversed: significant the
    other way; else not separable."""
    if p is None:
        return "–"
    if p < ALPHA and (diff > 0) == (better > 0):
        return "holds"
    if p < ALPHA:
        return "**reversed**"
    return "**not separable**"


def claim_rows(evaluation, a, b, label, measures):
    """Rows of the claims table: measures among goals (success ratio, McNemar), return (paired t),
    lost (lost-ball rate, McNemar); the sign says which direction the claim is (+1: a higher)."""
    row = paired(evaluation, a, b, label)
    out = []
    for measure, better in measures:
        if measure == "return":
            d = row["return_difference"]
            out.append("| %s | mean return | paired t | %.2f | %s | %s | %s |" % (
                label, d["mean"], ci_text(d["ci95"]), p_text(d["p"]), verdict(d["mean"], d["p"], better)))
        else:
            key, name = ("goals", "success ratio") if measure == "goals" else ("lost_balls", "lost-ball rate")
            m = row[key]
            out.append("| %s | %s (%d vs %d; only one: %d vs %d) | McNemar exact | %+.3f | %s | %s | %s |" % (
                label, name, m["a"], m["b"], m["a_only"], m["b_only"], m["rate_difference"],
                ci_text(m["ci95"], fmt="%+.3f"), p_text(m["mcnemar_p"]),
                verdict(m["rate_difference"], m["mcnemar_p"], better)))
    return out


CLAIMS_HEAD = ("| claim | measure | test | difference (a − b) | 95 % interval | p | reading |\n"
               "|---|---|---|---|---|---|---|")


def paired_table(evaluation):
    """Every paired row evaluate wrote (its first policy against each other one)."""
    out = ["| a | b | episodes | return a − b (95 %, paired t) | p | goals a / b (only one) | McNemar p "
           "| lost balls a / b (only one) | McNemar p |", "|---" * 9 + "|"]
    for row in evaluation.get("paired", []):
        a, b = short({"policy": row["a"]}), short({"policy": row["b"]})
        paired(evaluation, a, b, "paired table")  # the seeds check
        d, g, l = row["return_difference"], row["goals"], row["lost_balls"]
        out.append("| %s | %s | %d | %.2f %s | %s | %d / %d (%d / %d) | %s | %d / %d (%d / %d) | %s |" % (
            a, b, row["episodes"], d["mean"], ci_text(d["ci95"]), p_text(d["p"]), g["a"], g["b"],
            g["a_only"], g["b_only"], p_text(g["mcnemar_p"]), l["a"], l["b"], l["a_only"], l["b_only"],
            p_text(l["mcnemar_p"])))
    return "\n".join(out)


