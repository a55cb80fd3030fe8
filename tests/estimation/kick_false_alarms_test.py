"""scripts/kick_false_alarms refuses bad input with a clear message and exit code 2 (review of #14:
each was a traceback), and a two-episode run against the real CLI prints its count.

usage: kick_false_alarms_test.py SCRIPT ACTIVESENSE_BINARY
"""
import os
import re
import subprocess
import sys
import tempfile
import unittest

SCRIPT, BINARY = sys.argv[1], sys.argv[2]


def run(*args):
    return subprocess.run([sys.executable, SCRIPT, *args], capture_output=True, text=True,
                          timeout=120)


class KickFalseAlarms(unittest.TestCase):
    def refused(self, args, message):
        r = run(*args)
        self.assertEqual(r.returncode, 2, r.stderr)
        self.assertIn(message, r.stderr)
        self.assertNotIn("Traceback", r.stderr)

    def test_bad_binaries(self):
        self.refused(["--bin", "/nonexistent"], "--bin /nonexistent is not an executable file")
        self.refused(["--bin", "/etc/passwd"], "--bin /etc/passwd is not an executable file")
        self.refused(["--bin", "/tmp"], "--bin /tmp is not an executable file")
        with tempfile.TemporaryDirectory() as tmp:
            failing = os.path.join(tmp, "fails")
            with open(failing, "w") as f:
                f.write("#!/bin/sh\necho broken >&2\nexit 3\n")
            os.chmod(failing, 0o755)
            self.refused(["--bin", failing, "--episodes", "1"], "failed (exit 3): broken")

    def test_bad_policies(self):
        self.refused(["--bin", BINARY, "--policies", "bogus", "--episodes", "1"],
                     "a policy must be random, ball")
        self.refused(["--bin", BINARY, "--policies", ","], "none empty, got ','")
        self.refused(["--bin", BINARY, "--policies", "ball,"], "none empty, got 'ball,'")
        self.refused(["--bin", BINARY, "--policies", "../../etc/passwd", "--episodes", "1"],
                     "failed (exit 2)")

    def test_bad_numbers(self):
        for seed in ["-5", "99999999999999999999999", str(2**64)]:
            self.refused(["--bin", BINARY, "--seed", seed], "--seed must be from 0 to 2^64-1")
        for episodes in ["0", "-1", "100001"]:
            self.refused(["--bin", BINARY, "--episodes", episodes],
                         "--episodes must be from 1 to 100000")
        self.refused(["--bin", BINARY, "--episodes", "nan"], "invalid int value")
        self.refused(["--bin", BINARY, "--seed", "1e3"], "invalid int value")

    def test_a_short_run_counts_frames(self):
        r = run("--bin", BINARY, "--policies", "ball", "--episodes", "2", "--seed", "2001")
        self.assertEqual(r.returncode, 0, r.stderr)
        m = re.fullmatch(r"ball: v_b > 100 cm/s on (\d+) of (\d+) frames of a ball at rest .*"
                         r"in \d+ of 2 episodes; with the opponent within 60 cm of it \d+ of \d+; "
                         r"kicks while none was expected: (\d+) of (\d+)\n",
                         r.stdout)
        self.assertIsNotNone(m, r.stdout)
        self.assertGreater(int(m.group(2)), 0)  # a ball at rest was seen at all
        self.assertLessEqual(int(m.group(3)), int(m.group(4)))


if __name__ == "__main__":
    unittest.main(argv=sys.argv[:1])
