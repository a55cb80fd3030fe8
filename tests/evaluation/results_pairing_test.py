#!/usr/bin/python3
"""scripts/results_pairing.py against evaluate-shaped files: rows found either way round, and
files whose strategies are not the same episodes refused with a message, never paired."""
import copy
import os
import sys
import unittest

sys.dont_write_bytecode = True  # no __pycache__ in the checkout
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "scripts"))
import results_pairing as rp  # noqa: E402


def evaluation():
    seeds = [11, 12, 13]
    episodes = {"index": [0, 1, 2], "seed": seeds, "outcome": "GML"}
    row = {"a": "x/learned/policy.json", "b": "pointing", "episodes": 3,
           "return_difference": {"test": "paired t", "mean": 1.5, "ci95": [0.5, 2.5], "p": 0.01},
           "goals": {"a": 2, "b": 1, "a_only": 2, "b_only": 1, "mcnemar_p": 1.0,
                     "rate_difference": 1 / 3, "ci95": [-0.5, 1.0]},
           "lost_balls": {"a": 0, "b": 2, "a_only": 0, "b_only": 2, "mcnemar_p": 0.5,
                          "rate_difference": -2 / 3, "ci95": [-1.5, 0.2]}}
    return {"results": [{"policy": "x/learned/policy.json", "episodes": copy.deepcopy(episodes)},
                        {"policy": "pointing", "episodes": copy.deepcopy(episodes)}],
            "paired": [row]}


class Pairing(unittest.TestCase):
    def test_finds_the_row_and_turns_it(self):
        e = evaluation()
        self.assertEqual(rp.paired(e, "learned", "pointing", "t")["return_difference"]["mean"], 1.5)
        t = rp.paired(e, "pointing", "learned", "t")
        self.assertEqual(t["return_difference"]["mean"], -1.5)
        self.assertEqual(t["return_difference"]["ci95"], [-2.5, -0.5])
        self.assertEqual((t["lost_balls"]["a"], t["lost_balls"]["a_only"]), (2, 2))
        self.assertAlmostEqual(t["lost_balls"]["rate_difference"], 2 / 3)
        self.assertEqual(t["goals"]["mcnemar_p"], 1.0)

    def refused(self, e, a, b, words):
        with self.assertRaises(rp.PairingError) as c:
            rp.paired(e, a, b, "claim")
        self.assertIn(words, str(c.exception))

    def test_different_episode_counts_are_refused(self):
        e = evaluation()
        e["results"][1]["episodes"]["seed"] = [11, 12]
        self.refused(e, "learned", "pointing", "learned has 3 episodes and pointing 2; refused for pairing")

    def test_different_seeds_are_refused(self):
        e = evaluation()
        e["results"][1]["episodes"]["seed"] = [11, 99, 13]
        self.refused(e, "learned", "pointing", "episode 1 of learned has seed 12 and of pointing 99")

    def test_missing_records_rows_or_policies_are_refused(self):
        e = evaluation()
        del e["results"][1]["episodes"]
        self.refused(e, "learned", "pointing", "pointing has no per-episode records")
        self.refused(evaluation(), "learned", "greedy", "no policy greedy")
        e = evaluation()
        e["paired"] = []
        self.refused(e, "learned", "pointing", "paired no rows of learned and pointing")
        e = evaluation()
        e["paired"][0]["episodes"] = 1000
        self.refused(e, "learned", "pointing", "counts 1000 episodes, the records 3")

    def test_verdicts_need_significance_in_the_claimed_direction(self):
        self.assertEqual(rp.verdict(0.2, 0.01, +1), "holds")
        self.assertEqual(rp.verdict(-0.2, 0.01, -1), "holds")
        self.assertEqual(rp.verdict(-0.2, 0.01, +1), "**reversed**")
        self.assertEqual(rp.verdict(0.2, 0.2, +1), "**not separable**")
        self.assertEqual(rp.verdict(0.2, None, +1), "–")

    def test_claim_rows_carry_test_difference_interval_and_p(self):
        rows = rp.claim_rows(evaluation(), "learned", "pointing", "learned vs pointing",
                             (("goals", +1), ("return", +1), ("lost", -1)))
        self.assertIn("McNemar exact | +0.333 | [-0.500, +1.000] | 1 |", rows[0])
        self.assertIn("paired t | 1.50 | [0.50, 2.50] | 0.01 | holds", rows[1])
        self.assertIn("lost-ball rate (0 vs 2; only one: 0 vs 2)", rows[2])
        self.assertIn("paired t", rp.paired_table(evaluation()).splitlines()[0])


if __name__ == "__main__":
    unittest.main()
